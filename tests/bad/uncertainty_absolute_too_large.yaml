# An absolute mass uncertainty as large as the link's mass.
# expect: tests/bad/uncertainty_absolute_too_large.yaml:17:28: uncertainty.links.rod.mass.absolute: +-1 kg is not below the link's mass 1 kg (the true mass could be 0 or less)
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
  links:
    rod: {mass: {absolute: 1.0}}
