# A joint axis with two numbers.
# expect: tests/bad/axis_two_numbers.yaml:14:11: joints[0].axis: expected 3 numbers, got 2 numbers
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
    axis: [0, 1]
