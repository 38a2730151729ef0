# A revolute joint without an axis.
# expect: tests/bad/missing_axis.yaml:10:5: joints[0].axis: a revolute joint needs an axis
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
