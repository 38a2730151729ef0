# The elbow moves a link with no mass or inertia: M would be singular.
# expect: tests/bad/massless_joint.yaml:16:5: joints[1]: joint 'elbow' moves no mass or inertia, so the mass matrix is singular
name: arm
links:
  - name: upper
    mass: 1.0
    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.001}
  - name: tip
    mass: 0
joints:
  - name: shoulder
    type: revolute
    parent: world
    child: upper
    axis: [0, 1, 0]
  - name: elbow
    type: revolute
    parent: upper
    child: tip
    axis: [0, 1, 0]
