# 3-DOF spatial arm: base yaw, a tilted shoulder axis, a prismatic forearm,
# off-diagonal inertia, armature, and a tool fixed to the forearm.
name: arm3
links:
  - name: base
    mass: 2.0
    com: [0, 0, 0.05]
    inertia: {ixx: 0.01, iyy: 0.012, izz: 0.008, ixy: 0.001}
  - name: upper_arm
    mass: 1.5
    com: [0.15, 0.01, 0]
    inertia: {ixx: 0.002, iyy: 0.012, izz: 0.013, ixy: -0.0005, ixz: 0.0003, iyz: 0.0002}
  - name: forearm
    mass: 0.7
    com: [0.1, 0, 0.005]
    inertia: {ixx: 0.0008, iyy: 0.004, izz: 0.0041, ixz: 0.0001}
  - name: tool
    mass: 0.3
    com: [0.02, 0, 0]
    inertia: {ixx: 0.0002, iyy: 0.0003, izz: 0.0003}
joints:
  - name: yaw
    type: revolute
    parent: world
    child: base
    axis: [0, 0, 1]
    armature: 0.01
    friction: {viscous: 0.2, coulomb: 0.1}
    limits: {effort: 50, lower: -pi, upper: pi, velocity: 3}
  - name: shoulder
    type: revolute
    parent: base
    child: upper_arm
    origin: {xyz: [0, 0, 0.12], rpy: [pi/2, 0, 0]}
    axis: [0, 0.2, 1]
    armature: 0.01
    friction: {viscous: 0.2, coulomb: 0.1}
    limits: {effort: 40, lower: -2, upper: 2, velocity: 3}
  - name: extend
    type: prismatic
    parent: upper_arm
    child: forearm
    origin: {xyz: [0.3, 0, 0], rpy: [0, 0.1, 0]}
    axis: [1, 0, 0]
    armature: 0.05
    friction: {viscous: 5.0, coulomb: 1.0}
    limits: {effort: 100, lower: 0, upper: 0.2, velocity: 0.5}
  - name: tool_mount
    type: fixed
    parent: forearm
    child: tool
    origin: {xyz: [0.2, 0, 0], rpy: [0, 0, pi/4]}
controller:
  settling_time: [0.5, 0.5, 0.4]
