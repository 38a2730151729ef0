# A link attached by two joints.
# expect: tests/bad/two_parent_joints.yaml:18:12: joints[1].child: link 'rod' already has parent joint 'hinge' (line 10)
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
  - name: hinge2
    type: revolute
    parent: world
    child: rod
    axis: [1, 0, 0]
