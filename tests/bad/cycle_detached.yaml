# A tree from world plus a separate cycle b -> c -> b.
# expect: tests/bad/cycle_detached.yaml:18:5: joints[1]: joint 'bc' is not connected to world
# expect: tests/bad/cycle_detached.yaml:23:5: joints[2]: joint 'cb' is not connected to world
name: loop
links:
  - name: a
    mass: 1.0
  - name: b
    mass: 1.0
  - name: c
    mass: 1.0
joints:
  - name: wa
    type: revolute
    parent: world
    child: a
    axis: [0, 0, 1]
  - name: bc
    type: revolute
    parent: b
    child: c
    axis: [0, 0, 1]
  - name: cb
    type: revolute
    parent: c
    child: b
    axis: [0, 0, 1]
