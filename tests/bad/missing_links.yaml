# No links section.
# expect: tests/bad/missing_links.yaml:3:1: (document): missing required key 'links'
name: pendulum
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
