# atan2 with one argument.
# expect: tests/bad/expr_wrong_arity.yaml:6:11: links[0].mass: atan2() takes 2 argument(s)
name: pendulum
links:
  - name: rod
    mass: atan2(1)
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
