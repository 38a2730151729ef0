# The note's actuated pendulum: a uniform rod hinged at one end.
# q = 0 hangs straight down, q = pi is upright.
name: pendulum
gravity: [0, 0, -9.81]
links:
  - name: rod
    mass: 1.0                       # kg
    com: [0, 0, -0.5]               # m: half of the 1 m rod, below the hinge
    inertia:                        # kg m^2 about the COM: m l^2 / 12 across the rod
      ixx: 1.0*1.0**2/12
      iyy: 1.0*1.0**2/12
      izz: 0.0
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
    friction: {viscous: 0.1, coulomb: 0.0}
    limits: {effort: 20.0, velocity: 20.0}
controller:
  settling_time: 1.0                # s, to 2 % of the initial error
  threshold: 0.02
