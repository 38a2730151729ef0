# The settling time that gives gains no float holds, beside an unknown key and an
# unknown joint, on a YAML description: all three at once.
# on: examples/arm3.yaml
# expect: tests/bad_overlay/settling_time_too_small.yaml:7:1: join: unknown key; did you mean 'joints'?
# expect: tests/bad_overlay/settling_time_too_small.yaml:9:3: joints.elbow: no joint named 'elbow' in the description
# expect: tests/bad_overlay/settling_time_too_small.yaml:11:18: controller.settling_time: settling time 1e-30 s gives gains kp = (P/t_s)^2
join: {yaw: {armature: 0.1}}
joints:
  elbow: {armature: 0.1}
controller:
  settling_time: 1e-30
