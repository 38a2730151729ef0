# The Unimation Puma 560 as a DH table (docs/dh.md): the Robotics Toolbox's
# rtb.models.DH.Puma560() (Corke; kinematics of Paul and Zhang, dynamics of Armstrong,
# Khatib and Burdick), typed in as its datasheet gives it.
#   ctcgen check examples/puma560_dh.yaml && ctcgen build examples/puma560_dh.yaml
# Standard DH: T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); each link's mass, COM
# and inertia (about the COM) in its own DH frame i. The toolbox refers motor inertia and
# friction to the motor: the joint sees armature Jm G^2, viscous friction B G^2 and Coulomb
# friction |G| Tc. ctcgen's Coulomb friction is symmetric: the mean of the toolbox's Tc+
# and |Tc-| is used. Link 1's mass is not in the toolbox (0 there, with inertia 0.35 about
# its axis, which no rigid body has); 1 kg at its COM on joint 1's axis adds nothing to
# M, C or G.
name: puma560
convention: standard
gravity: [0, 0, -9.81]
dh:
  - joint: waist
    link: link1
    type: revolute
    a: 0
    alpha: pi/2
    d: 0.67183
    theta: 0
    mass: 1.0
    com: [0, 0, 0]
    inertia: {ixx: 0, iyy: 0.35, izz: 0}
    armature: 200e-6 * 62.6111**2
    friction: {viscous: 1.48e-3 * 62.6111**2, coulomb: 62.6111 * (0.395 + 0.435) / 2}
    limits: {lower: -160 * pi / 180, upper: 160 * pi / 180}
  - joint: shoulder
    link: link2
    type: revolute
    a: 0.4318
    alpha: 0
    d: 0
    theta: 0
    mass: 17.4
    com: [-0.3638, 0.006, 0.2275]
    inertia: {ixx: 0.13, iyy: 0.524, izz: 0.539}
    armature: 200e-6 * 107.815**2
    friction: {viscous: 0.817e-3 * 107.815**2, coulomb: 107.815 * (0.126 + 0.071) / 2}
    limits: {lower: -45 * pi / 180, upper: 225 * pi / 180}
  - joint: elbow
    link: link3
    type: revolute
    a: 0.0203
    alpha: -pi/2
    d: 0.15005
    theta: 0
    mass: 4.8
    com: [-0.0203, -0.0141, 0.070]
    inertia: {ixx: 0.066, iyy: 0.086, izz: 0.0125}
    armature: 200e-6 * 53.7063**2
    friction: {viscous: 1.38e-3 * 53.7063**2, coulomb: 53.7063 * (0.132 + 0.105) / 2}
    limits: {lower: -225 * pi / 180, upper: 45 * pi / 180}
  - joint: wrist_roll
    link: link4
    type: revolute
    a: 0
    alpha: pi/2
    d: 0.4318
    theta: 0
    mass: 0.82
    com: [0, 0.019, 0]
    inertia: {ixx: 1.8e-3, iyy: 1.3e-3, izz: 1.8e-3}
    armature: 33e-6 * 76.0364**2
    friction: {viscous: 71.2e-6 * 76.0364**2, coulomb: 76.0364 * (11.2e-3 + 16.9e-3) / 2}
    limits: {lower: -110 * pi / 180, upper: 170 * pi / 180}
  - joint: wrist_bend
    link: link5
    type: revolute
    a: 0
    alpha: -pi/2
    d: 0
    theta: 0
    mass: 0.34
    com: [0, 0, 0]
    inertia: {ixx: 0.3e-3, iyy: 0.4e-3, izz: 0.3e-3}
    armature: 33e-6 * 71.923**2
    friction: {viscous: 82.6e-6 * 71.923**2, coulomb: 71.923 * (9.26e-3 + 14.5e-3) / 2}
    limits: {lower: -100 * pi / 180, upper: 100 * pi / 180}
  - joint: wrist_swivel
    link: link6
    type: revolute
    a: 0
    alpha: 0
    d: 0
    theta: 0
    mass: 0.09
    com: [0, 0, 0.032]
    inertia: {ixx: 0.15e-3, iyy: 0.15e-3, izz: 0.04e-3}
    armature: 33e-6 * 76.686**2
    friction: {viscous: 36.7e-6 * 76.686**2, coulomb: 76.686 * (3.96e-3 + 10.5e-3) / 2}
    limits: {lower: -266 * pi / 180, upper: 266 * pi / 180}
controller:
  settling_time: 0.5
