# world as a joint's child.
# expect: tests/bad/child_is_world.yaml:18:12: joints[1].child: world cannot be a child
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
  - name: back
    type: fixed
    parent: rod
    child: world
