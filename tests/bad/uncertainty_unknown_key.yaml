# A misspelt key of the uncertainty.
# expect: tests/bad/uncertainty_unknown_key.yaml:16:3: uncertainty.link: unknown key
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
uncertainty:
  link: {rod: {mass: 0.2}}
