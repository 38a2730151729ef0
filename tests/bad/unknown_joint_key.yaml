# A misspelt joint key.
# expect: tests/bad/unknown_joint_key.yaml:15:5: joints[0].limit: unknown key; did you mean 'limits'?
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
    limit: {effort: 10}
