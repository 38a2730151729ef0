# An unknown name in an expression.
# expect: tests/bad/expr_unknown_name.yaml:6:11: links[0].mass: unknown name 'm'
name: pendulum
links:
  - name: rod
    mass: 2*m
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
