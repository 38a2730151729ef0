# A negative friction uncertainty.
# expect: tests/bad/uncertainty_joint_friction_negative.yaml:16:29: uncertainty.joints.hinge.viscous: must be >= 0, got -0.1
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
uncertainty:
  joints: {hinge: {viscous: -0.1}}
