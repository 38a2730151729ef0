# A link's mass known only to a fraction of 1 or more.
# expect: tests/bad/uncertainty_fraction_ge_one.yaml:16:23: uncertainty.links.rod.mass: a fraction of the mass must be below 1, got 1.5 (the true mass could be 0 or less)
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
  links: {rod: {mass: 1.5}}
