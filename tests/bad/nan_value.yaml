# NaN in a centre of mass.
# expect: tests/bad/nan_value.yaml:7:14: links[0].com[1]: .nan is not a finite number
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, .nan, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
