# Both forms of a mass uncertainty at once.
# expect: tests/bad/uncertainty_relative_and_absolute.yaml:17:17: uncertainty.links.rod.mass: give exactly one of relative and absolute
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
    rod: {mass: {relative: 0.1, absolute: 0.1}}
