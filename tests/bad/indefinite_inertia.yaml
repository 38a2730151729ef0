# Products of inertia so large the tensor is indefinite.
# expect: tests/bad/indefinite_inertia.yaml:8:14: links[0].inertia: inertia is not positive semi-definite (principal moments [-0.4, 0.1, 0.6])
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1, ixy: 0.5}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
