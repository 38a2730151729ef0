# A link with negative mass.
# expect: tests/bad/negative_mass.yaml:6:11: links[0].mass: must be >= 0, got -1
name: pendulum
links:
  - name: rod
    mass: -1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
