# A joint axis of length zero.
# expect: tests/bad/zero_axis.yaml:14:11: joints[0].axis: axis is the zero vector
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
    axis: [0, 0, 0]
