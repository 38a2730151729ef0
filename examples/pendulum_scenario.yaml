# The note's experiment: the pendulum rests at the bottom, tracks a step to the
# upright configuration, is pushed while it balances inverted, and returns to the
# bottom. Controller: computed torque with the description's settling time (1 s).
robot: pendulum.yaml
horizon: 9.0                    # s
dt: 0.001                       # integrator step [s]
control_rate: 1000              # Hz: the controller runs every step (zero-order hold)
integrator: rk4
initial: {q: [0.0], qd: [0.0]}  # at rest, hanging down
reference:
  - joint: hinge
    steps:
      - {t: 0.5, q: pi}         # step to upright
      - {t: 6.0, q: 0}          # and back down
disturbances:
  - {joint: hinge, start: 3.0, end: 3.1, effort: 8.0}   # a push of 8 N m for 0.1 s
saturation: false               # the method itself ignores effort limits (the note, sec. 3)
