# An expression that calls __import__.
# expect: tests/bad/expr_import.yaml:6:11: links[0].mass: only the functions abs, acos
name: pendulum
links:
  - name: rod
    mass: __import__('os')
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
