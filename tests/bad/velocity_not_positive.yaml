# A negative velocity limit.
# expect: tests/bad/velocity_not_positive.yaml:15:24: joints[0].limits.velocity: must be > 0, got -5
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
    limits: {velocity: -5}
