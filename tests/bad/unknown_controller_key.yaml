# A misspelt controller key.
# expect: tests/bad/unknown_controller_key.yaml:16:3: controller.settle_time: unknown key; did you mean 'settling_time'?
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
  settle_time: 1.0
