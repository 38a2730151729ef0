# No joints section.
# expect: tests/bad/missing_joints.yaml:3:1: (document): missing required key 'joints'
name: pendulum
links:
  - name: rod
    mass: 1.0
