# A boundary layer of zero width.
# expect: tests/bad/uncertainty_boundary_layer_zero.yaml:17:19: uncertainty.boundary_layer: must be > 0, got 0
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
  links: {rod: {mass: 0.2}}
  boundary_layer: 0
