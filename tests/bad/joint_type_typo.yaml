# A misspelt joint type.
# expect: tests/bad/joint_type_typo.yaml:11:11: joints[0].type: unknown joint type 'revolut'; did you mean 'revolute'?
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolut
    parent: world
    child: rod
    axis: [0, 1, 0]
