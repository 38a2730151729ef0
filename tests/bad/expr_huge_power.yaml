# 9**9**9 must be refused before it is computed.
# expect: tests/bad/expr_huge_power.yaml:6:11: links[0].mass: exponent is out of range
name: pendulum
links:
  - name: rod
    mass: 9**9**9
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
