# An overlay that is not a mapping: one problem (nothing else can be read).
# on: examples/rrbot.urdf
# expect: tests/bad_overlay/not_a_mapping.yaml:4:1: (document): expected a mapping, got a list
- controller: {settling_time: 0.5}
