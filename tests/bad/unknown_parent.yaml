# A parent that is not a link (typo).
# expect: tests/bad/unknown_parent.yaml:19:13: joints[1].parent: unknown link 'uper'; did you mean 'upper'?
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
  - name: elbow
    type: revolute
    parent: uper
    child: lower
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
