# A misspelt top-level key.
# expect: tests/bad/unknown_top_level_key.yaml:15:1: gravty: unknown key; did you mean 'gravity'?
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
gravty: [0, 0, -9.81]
