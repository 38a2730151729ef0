# A settling threshold of 100 %.
# expect: tests/bad/threshold_ge_one.yaml:16:14: controller.threshold: must be below 1 (a fraction of the initial error), got 1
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
  threshold: 1.0
