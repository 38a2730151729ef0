# The same key twice in one mapping.
# expect: tests/bad/duplicate_key.yaml:7:5: links[0].mass: key appears twice
name: pendulum
links:
  - name: rod
    mass: 1.0
    mass: 2.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
