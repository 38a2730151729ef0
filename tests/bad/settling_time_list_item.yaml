# A negative entry in a settling-time list.
# expect: tests/bad/settling_time_list_item.yaml:24:24: controller.settling_time[1]: must be > 0, got -0.5
name: arm
links:
  - name: upper
    mass: 1.0
    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.001}
  - name: lower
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
    child: lower
    origin: {xyz: [0, 0, -0.5]}
    axis: [0, 1, 0]
controller:
  settling_time: [1.0, -0.5]
