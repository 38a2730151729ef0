# Two joints with one name.
# expect: tests/bad/duplicate_joint_name.yaml:17:11: joints[1].name: duplicate joint name 'shoulder' (first at line 12)
name: arm
links:
  - name: upper
    mass: 1.0
    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.001}
  - name: lower
    mass: 0.8
    inertia: {ixx: 0.01, iyy: 0.01, izz: 0.001}
joints:
  - name: shoulder
    type: revolute
    parent: world
    child: upper
    axis: [0, 1, 0]
  - name: shoulder
    type: revolute
    parent: upper
    child: lower
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
