# An expression with a lambda.
# expect: tests/bad/expr_lambda.yaml:6:11: links[0].mass: lambda is not allowed in a number
name: pendulum
links:
  - name: rod
    mass: 'lambda: 1'
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
