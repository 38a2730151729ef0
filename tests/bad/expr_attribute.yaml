# An expression with attribute access.
# expect: tests/bad/expr_attribute.yaml:6:11: links[0].mass: attribute access is not allowed in a number
name: pendulum
links:
  - name: rod
    mass: a.b
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
