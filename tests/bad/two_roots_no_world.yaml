# No joint from world and two unattached links.
# expect: tests/bad/two_roots_no_world.yaml:9:5: links[2]: link 'spare' has no parent joint, so the tree has two roots ('base' and 'spare')
name: split
links:
  - name: base
    mass: 1.0
  - name: arm
    mass: 1.0
  - name: spare
    mass: 1.0
joints:
  - name: j1
    type: revolute
    parent: base
    child: arm
    axis: [0, 0, 1]
