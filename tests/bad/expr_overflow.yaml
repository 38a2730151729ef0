# exp(1000) overflows a double.
# expect: tests/bad/expr_overflow.yaml:6:11: links[0].mass: result is too large
name: pendulum
links:
  - name: rod
    mass: exp(1000)
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
