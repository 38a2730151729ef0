# Principal moments 0.01, 0.01, 0.1 break I1 + I2 >= I3 (an error only under --strict).
# strict
# expect: tests/bad/triangle_inequality.yaml:9:14: links[0].inertia: link 'rod': principal moments [0.01, 0.01, 0.1] break the triangle inequality I1 + I2 >= I3 (--strict)
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.01, iyy: 0.01, izz: 0.1}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
