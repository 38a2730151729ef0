# A payload on a link that does not exist.
# expect: tests/bad/uncertainty_payload_unknown_link.yaml:16:19: uncertainty.payload.link: no link named 'tool'
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
uncertainty:
  payload: {link: tool, mass: 2.0}
