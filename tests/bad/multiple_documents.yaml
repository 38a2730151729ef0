# Two YAML documents in one file.
# expect: tests/bad/multiple_documents.yaml:15:1: (syntax): YAML syntax error: but found another document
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
---
name: other
