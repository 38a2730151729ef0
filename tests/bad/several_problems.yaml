# Several independent problems: all are reported, sorted by line.
# expect: tests/bad/several_problems.yaml:9:7: name: 'my arm' is not a valid name
# expect: tests/bad/several_problems.yaml:10:10: gravity: expected 3 numbers, got 2 numbers
# expect: tests/bad/several_problems.yaml:13:11: links[0].mass: must be >= 0, got -1
# expect: tests/bad/several_problems.yaml:17:5: links[1].colour: unknown key
# expect: tests/bad/several_problems.yaml:20:11: joints[0].type: unknown joint type 'revolut'; did you mean 'revolute'?
# expect: tests/bad/several_problems.yaml:28:11: joints[1].axis: axis is the zero vector
# expect: tests/bad/several_problems.yaml:29:22: joints[1].limits.effort: must be > 0, got -3
name: my arm
gravity: [0, 0]
links:
  - name: upper
    mass: -1.0
    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.001}
  - name: lower
    mass: 0.5
    colour: red
joints:
  - name: shoulder
    type: revolut
    parent: world
    child: upper
    axis: [0, 1, 0]
  - name: elbow
    type: revolute
    parent: upper
    child: lower
    axis: [0, 0, 0]
    limits: {effort: -3}
