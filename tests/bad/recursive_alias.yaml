# An alias inside its own anchor: an infinitely deep value.
# expect: tests/bad/recursive_alias.yaml:15:13: controller.settling_time: a YAML alias inside its own anchor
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
controller: &c {settling_time: *c}
