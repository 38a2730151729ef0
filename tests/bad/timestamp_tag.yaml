# An unquoted date resolves to a timestamp, which is not allowed.
# expect: tests/bad/timestamp_tag.yaml:5:11: links[0].name: YAML tag 'tag:yaml.org,2002:timestamp' is not allowed
name: pendulum
links:
  - name: 2020-01-01
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
