# The document is a single scalar.
# expect: tests/bad/top_level_scalar.yaml:3:1: (document): expected a mapping, got a scalar
pendulum
