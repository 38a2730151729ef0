# A payload of no mass.
# expect: tests/bad/uncertainty_payload_not_positive.yaml:16:30: uncertainty.payload.mass: must be > 0, got 0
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
  payload: {link: rod, mass: 0}
