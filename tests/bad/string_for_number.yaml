# A word where a number is expected.
# expect: tests/bad/string_for_number.yaml:6:11: links[0].mass: unknown name 'heavy'
name: pendulum
links:
  - name: rod
    mass: heavy
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
