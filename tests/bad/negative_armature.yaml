# Negative armature.
# expect: tests/bad/negative_armature.yaml:15:15: joints[0].armature: must be >= 0, got -0.01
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
    axis: [0, 1, 0]
    armature: -0.01
