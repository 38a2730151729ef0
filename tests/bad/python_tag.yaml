# A Python-object YAML tag (would run a command under an unsafe loader).
# expect: tests/bad/python_tag.yaml:3:7: name: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed
name: !!python/object/apply:os.system ["echo hi"]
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
