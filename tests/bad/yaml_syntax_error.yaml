# An unclosed flow sequence.
# expect: tests/bad/yaml_syntax_error.yaml:8:12: (syntax): YAML syntax error: expected ',' or ']', but got ':'
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
