# A Latin-1 byte (0xe9) in a link name: the file is not UTF-8.
# expect: tests/bad/not_utf8.yaml:5:15: (file): not UTF-8 text
name: pendulum
links:
  - name: rod_é
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
