# controller written as a number.
# expect: tests/bad/controller_not_mapping.yaml:15:13: controller: expected a mapping, got a scalar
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
controller: 1.0
