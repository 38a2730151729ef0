# Only fixed joints: nothing to control.
# expect: tests/bad/no_actuated_joint.yaml:10:3: joints: no revolute or prismatic joint: nothing to control
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}
joints:
  - name: hinge
    type: fixed
    parent: world
    child: rod
    axis: [0, 1, 0]
