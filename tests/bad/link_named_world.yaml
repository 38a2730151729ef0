# 'world' is reserved for the fixed frame.
# expect: tests/bad/link_named_world.yaml:5:11: links[0].name: 'world' is reserved for the fixed frame
name: pendulum
links:
  - name: world
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: world
    axis: [0, 1, 0]
