# Nesting 100 levels deep: more than a description needs.
# expect: tests/bad/deep_nesting.yaml:15:73: (syntax): YAML nests more than 64 levels deep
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
gravity: [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]
