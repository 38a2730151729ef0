# A massless link cannot have inertia.
# expect: tests/bad/zero_mass_with_inertia.yaml:6:11: links[0].mass: a link with zero mass must have zero inertia
name: pendulum
links:
  - name: rod
    mass: 0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
