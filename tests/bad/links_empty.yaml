# An empty list of links.
# expect: tests/bad/links_empty.yaml:4:8: links: expected a non-empty list of links
name: pendulum
links: []
joints:
  - name: hinge
    type: revolute
    parent: world
    child: rod
    axis: [0, 1, 0]
