# The robot name is a list.
# expect: tests/bad/name_not_a_string.yaml:3:7: name: expected a name, got a list
name: [pendulum]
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
