# Three settling times for two actuated joints.
# expect: tests/bad/settling_time_wrong_length.yaml:24:18: controller.settling_time: expected one value or 2 (one per actuated joint), got 3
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
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
controller:
  settling_time: [1.0, 1.0, 1.0]
