# Every kind of problem an overlay can have, reported at once (before issue 23: one
# kind per run: unknown keys, then the unknown joint, then the values, then the
# settling time), sorted by line.
# on: examples/rrbot.urdf
# expect: tests/bad_overlay/several_problems.yaml:14:1: controler: unknown key; did you mean 'controller'?
# expect: tests/bad_overlay/several_problems.yaml:15:10: gravity: expected 3 numbers, got 2 numbers
# expect: tests/bad_overlay/several_problems.yaml:17:3: joints.elbw: no joint named 'elbw' in the description; did you mean 'elbow'?
# expect: tests/bad_overlay/several_problems.yaml:18:24: joint 'shoulder'.armature: must be >= 0, got -2
# expect: tests/bad_overlay/several_problems.yaml:18:28: joints.shoulder.axis: an overlay sets only armature, friction and limits of a joint
# expect: tests/bad_overlay/several_problems.yaml:18:56: joint 'shoulder'.friction.viscus: unknown key; did you mean 'viscous'?
# expect: tests/bad_overlay/several_problems.yaml:20:24: joint 'elbow'.limits.velocity: must be > 0, got -3
# expect: tests/bad_overlay/several_problems.yaml:22:24: controller.settling_time[1]: must be > 0, got -1
# expect: tests/bad_overlay/several_problems.yaml:24:31: uncertainty.links.uper: no link named 'uper'; did you mean 'upper'?
controler: {settling_time: 1}
gravity: [0, 0]
joints:
  elbw: {armature: 0.1}
  shoulder: {armature: -2, axis: [1, 0, 0], friction: {viscus: 0.1}}
  elbow:
    limits: {velocity: -3}
controller:
  settling_time: [0.5, -1]
uncertainty:
  links: {lower: {mass: 0.2}, uper: {mass: 0.2}}
