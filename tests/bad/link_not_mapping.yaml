# A link written as a bare name.
# expect: tests/bad/link_not_mapping.yaml:5:5: links[0]: expected a mapping, got a scalar
name: pendulum
links:
  - rod
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
