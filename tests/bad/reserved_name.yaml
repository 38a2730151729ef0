# The robot name is a C keyword.
# expect: tests/bad/reserved_name.yaml:3:7: name: 'int' is a reserved word in C or Python
name: int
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
