# A mapping key that is a list.
# expect: tests/bad/non_scalar_key.yaml:15:3: (document): mapping keys must be plain names
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
? [a, b]
: 1
