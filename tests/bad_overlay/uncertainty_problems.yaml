# Uncertainty problems point into the overlay, with a bad name and a settling-time list
# of the wrong length, on a 7-joint arm of example-robot-data (Unitree Z1).
# on: example-robot-data:z1_description/urdf/z1.urdf
# expect: tests/bad_overlay/uncertainty_problems.yaml:10:7: name: 'z 1' is not a valid name
# expect: tests/bad_overlay/uncertainty_problems.yaml:12:18: controller.settling_time: expected one value or 7 (one per actuated joint), got 2
# expect: tests/bad_overlay/uncertainty_problems.yaml:14:26: uncertainty.links.link02.mass: a fraction of the mass must be below 1, got 1.5
# expect: tests/bad_overlay/uncertainty_problems.yaml:15:12: uncertainty.joints.joint9: no actuated joint named 'joint9'
# expect: tests/bad_overlay/uncertainty_problems.yaml:16:51: uncertainty.payload.inertia: payload: principal moments [1, 1, 3] break the triangle inequality I1 + I2 >= I3
# expect: tests/bad_overlay/uncertainty_problems.yaml:17:3: uncertainty.boundry_layer: unknown key; did you mean 'boundary_layer'?
name: z 1
controller:
  settling_time: [0.5, 0.5]
uncertainty:
  links: {link02: {mass: 1.5}}
  joints: {joint9: {viscous: 0.1}}
  payload: {link: gripperMover, mass: 1, inertia: {ixx: 1, iyy: 1, izz: 3}}
  boundry_layer: 0.01
