# A function called with a keyword argument.
# expect: tests/bad/expr_keyword_argument.yaml:6:11: links[0].mass: keyword arguments are not allowed
name: pendulum
links:
  - name: rod
    mass: sqrt(x=2)
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
