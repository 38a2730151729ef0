# A centre of mass written as one number.
# expect: tests/bad/vector_not_a_list.yaml:7:10: links[0].com: expected 3 numbers, got a scalar
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: -0.5
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
