# A zero effort limit.
# expect: tests/bad/effort_not_positive.yaml:15:22: joints[0].limits.effort: must be > 0, got 0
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
    limits: {effort: 0}
