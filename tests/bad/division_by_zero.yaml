# A division by zero in an expression.
# expect: tests/bad/division_by_zero.yaml:7:17: links[0].com[2]: division by zero
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5/0]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
