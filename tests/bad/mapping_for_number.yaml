# A mapping where a number is expected.
# expect: tests/bad/mapping_for_number.yaml:6:11: links[0].mass: expected a number, got a mapping
name: pendulum
links:
  - name: rod
    mass: {kg: 1.0}
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
