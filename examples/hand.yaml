# A small tree: a wrist joint carrying a palm with two finger branches
# (a two-joint finger and a one-joint thumb with a sliding tip).
name: hand
gravity: [0, 0, -9.81]
links:
  - name: palm
    mass: 0.4
    com: [0, 0, 0.04]
    inertia: {ixx: 0.0004, iyy: 0.0003, izz: 0.0002}
  - name: finger_proximal
    mass: 0.05
    com: [0, 0, 0.02]
    inertia: {ixx: 8e-6, iyy: 8e-6, izz: 1e-6}
  - name: finger_distal
    mass: 0.03
    com: [0, 0, 0.015]
    inertia: {ixx: 3e-6, iyy: 3e-6, izz: 5e-7, ixy: 2e-7}
  - name: thumb
    mass: 0.06
    com: [0.01, 0, 0.02]
    inertia: {ixx: 9e-6, iyy: 1e-5, izz: 2e-6}
  - name: thumb_tip
    mass: 0.02
    com: [0, 0, 0.01]
    inertia: {ixx: 1e-6, iyy: 1e-6, izz: 3e-7}
joints:
  - name: wrist
    type: revolute
    parent: world
    child: palm
    axis: [1, 0, 0]
    armature: 0.001
    friction: {viscous: 0.01}
    limits: {effort: 5, lower: -1.5, upper: 1.5}
  - name: finger_base
    type: revolute
    parent: palm
    child: finger_proximal
    origin: {xyz: [0.02, 0, 0.08]}
    axis: [0, 1, 0]
    armature: 1e-4
    friction: {viscous: 0.002, coulomb: 0.001}
    limits: {effort: 1, lower: 0, upper: 1.6}
  - name: finger_tip
    type: revolute
    parent: finger_proximal
    child: finger_distal
    origin: {xyz: [0, 0, 0.04]}
    axis: [0, 1, 0]
    armature: 1e-4
    friction: {viscous: 0.002, coulomb: 0.001}
    limits: {effort: 1, lower: 0, upper: 1.6}
  - name: thumb_base
    type: revolute
    parent: palm
    child: thumb
    origin: {xyz: [-0.03, 0, 0.03], rpy: [0, 0, -pi/6]}
    axis: [1, 1, 0]
    armature: 1e-4
    friction: {viscous: 0.002}
    limits: {effort: 1, lower: -0.5, upper: 1.2}
  - name: thumb_slide
    type: prismatic
    parent: thumb
    child: thumb_tip
    origin: {xyz: [0.0, 0, 0.04]}
    axis: [0, 0, 1]
    armature: 0.01
    friction: {viscous: 0.5}
    limits: {effort: 10, lower: 0, upper: 0.02}
controller:
  settling_time: 0.3
