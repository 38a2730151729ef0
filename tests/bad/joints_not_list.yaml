# joints is a mapping, not a list.
# expect: tests/bad/joints_not_list.yaml:10:3: joints: expected a non-empty list of joints
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  hinge: {type: revolute, parent: world, child: rod}
