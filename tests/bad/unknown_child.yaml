# A child that is not a link.
# expect: tests/bad/unknown_child.yaml:13:12: joints[0].child: unknown link 'stick'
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
    child: stick
    axis: [0, 1, 0]
