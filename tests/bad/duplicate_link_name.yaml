# Two links with one name.
# expect: tests/bad/duplicate_link_name.yaml:8:11: links[1].name: duplicate link name 'upper' (first at line 5)
name: arm
links:
  - name: upper
    mass: 1.0
    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.001}
  - name: upper
    mass: 0.8
    inertia: {ixx: 0.01, iyy: 0.01, izz: 0.001}
joints:
  - name: shoulder
    type: revolute
    parent: world
    child: upper
    axis: [0, 1, 0]
  - name: elbow
    type: revolute
    parent: upper
    child: upper
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
