# A -> B -> A with no joint from world.
# expect: tests/bad/cycle.yaml:10:5: joints: the joints form a cycle: every link has a parent
name: loop
links:
  - name: a
    mass: 1.0
  - name: b
    mass: 1.0
joints:
  - name: ab
    type: revolute
    parent: a
    child: b
    axis: [0, 0, 1]
  - name: ba
    type: revolute
    parent: b
    child: a
    axis: [0, 0, 1]
