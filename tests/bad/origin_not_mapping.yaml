# An origin written as a list.
# expect: tests/bad/origin_not_mapping.yaml:21:13: joints[1].origin: expected a mapping, got a list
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
    parent: upper
    child: lower
    origin: [0, 0, -0.5]
    axis: [0, 1, 0]
