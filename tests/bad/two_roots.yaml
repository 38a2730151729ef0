# Link 'loose' is attached to nothing.
# expect: tests/bad/two_roots.yaml:9:5: links[1]: link 'loose' has no parent joint, so the tree has two roots (world and 'loose')
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
  - name: loose
    mass: 0.5
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
