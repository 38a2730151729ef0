# A misspelt link key.
# expect: tests/bad/unknown_link_key.yaml:8:5: links[0].inertial: unknown key; did you mean 'inertia'?
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertial: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
