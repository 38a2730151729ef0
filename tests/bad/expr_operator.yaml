# The % operator is not part of the grammar.
# expect: tests/bad/expr_operator.yaml:6:11: links[0].mass: operator % is not allowed; use + - * / **
name: pendulum
links:
  - name: rod
    mass: 7 % 2
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
