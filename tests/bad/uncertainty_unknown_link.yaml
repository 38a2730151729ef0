# Uncertainty on a link that does not exist.
# expect: tests/bad/uncertainty_unknown_link.yaml:16:11: uncertainty.links.rdo: no link named 'rdo'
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
  links: {rdo: {mass: 0.2}}
