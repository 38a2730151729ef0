# Inertia written as a list.
# expect: tests/bad/inertia_not_mapping.yaml:8:14: links[0].inertia: expected a mapping, got a list
name: pendulum
links:
  - name: rod
    mass: 1.0
    com: [0, 0, -0.5]
    inertia: [0.08, 0.08, 0.001]
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
