# Planar 2R arm (double pendulum) swinging in the x-z plane; both axes along y.
name: double_pendulum
links:
  - name: upper
    mass: 1.0
    com: [0, 0, -0.25]
    inertia: {ixx: 1.0*0.5**2/12, iyy: 1.0*0.5**2/12, izz: 0.0}
  - name: lower
    mass: 0.8
    com: [0, 0, -0.2]
    inertia: {ixx: 0.8*0.4**2/12, iyy: 0.8*0.4**2/12, izz: 0.0}
joints:
  - name: shoulder
    type: revolute
    parent: world
    child: upper
    axis: [0, 1, 0]
    friction: {viscous: 0.05, coulomb: 0.02}
    limits: {effort: 40}
  - name: elbow
    type: revolute
    parent: upper
    child: lower
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
    friction: {viscous: 0.05, coulomb: 0.02}
    limits: {effort: 20}
controller:
  settling_time: [0.8, 0.6]
