# The lower limit above the upper limit.
# expect: tests/bad/limits_lower_ge_upper.yaml:15:33: joints[0].limits.upper: upper limit -1 is not above lower limit 1
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
    limits: {lower: 1.0, upper: -1.0}
