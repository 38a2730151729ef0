# A key indented deeper than its siblings.
# expect: tests/bad/yaml_bad_indent.yaml:6:11: (syntax): YAML syntax error: mapping values are not allowed here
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
