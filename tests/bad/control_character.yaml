# A control character (BEL) inside a value.
# expect: tests/bad/control_character.yaml:5:13: (syntax): character 0x0007 is not allowed in YAML
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
