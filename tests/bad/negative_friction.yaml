# Negative viscous friction.
# expect: tests/bad/negative_friction.yaml:15:25: joints[0].friction.viscous: must be >= 0, got -0.1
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
    friction: {viscous: -0.1}
