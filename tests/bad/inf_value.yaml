# An infinite mass.
# expect: tests/bad/inf_value.yaml:6:11: links[0].mass: .inf is not a finite number
name: pendulum
links:
  - name: rod
    mass: .inf
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
