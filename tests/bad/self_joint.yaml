# A joint from a link to itself.
# expect: tests/bad/self_joint.yaml:18:12: joints[1].child: a joint cannot connect a link to itself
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
  - name: spin
    type: revolute
    parent: rod
    child: rod
    axis: [0, 0, 1]
