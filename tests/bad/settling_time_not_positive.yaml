# A zero settling time.
# expect: tests/bad/settling_time_not_positive.yaml:16:18: controller.settling_time: must be > 0, got 0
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
controller:
  settling_time: 0
