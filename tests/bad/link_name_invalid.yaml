# A link name with a leading space.
# expect: tests/bad/link_name_invalid.yaml:5:11: links[0].name: ' rod' is not a valid name
name: pendulum
links:
  - name: " rod"
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
