# arm3 (examples/arm3.yaml) moving all three joints at once: a step on each at 0.2 s
# and back at 2.2 s. `ctcgen tune` finds the shortest settling times whose effort
# stays within the joints' limits for it (docs/tuning.md); through M(q) and C(q, qd)
# each joint's step also asks for effort at the others.
robot: arm3.yaml
horizon: 4.0                    # s
dt: 0.001                       # integrator step [s]
control_rate: 1000              # Hz
integrator: rk4
initial: {q: [0.0, 0.0, 0.05], qd: [0.0, 0.0, 0.0]}
reference:
  - joint: yaw
    steps: [{t: 0.2, q: 1.0}, {t: 2.2, q: 0.0}]
  - joint: shoulder
    steps: [{t: 0.2, q: 0.8}, {t: 2.2, q: 0.0}]
  - joint: extend
    steps: [{t: 0.2, q: 0.15}, {t: 2.2, q: 0.05}]
