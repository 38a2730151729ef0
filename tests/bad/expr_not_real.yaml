# sqrt of a negative number.
# expect: tests/bad/expr_not_real.yaml:6:11: links[0].mass: sqrt() is undefined for [-1.0]
name: pendulum
links:
  - name: rod
    mass: sqrt(-1)
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
