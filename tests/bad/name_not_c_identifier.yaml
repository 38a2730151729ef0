# The robot name must be a C identifier.
# expect: tests/bad/name_not_c_identifier.yaml:3:7: name: 'my-arm' is not a valid name
name: my-arm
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
