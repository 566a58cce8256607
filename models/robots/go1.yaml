# Unitree Go1 from example-robot-data (pip install 'panther-drake[robots]').
# Mass, inertia, link lengths, offsets, axes, torque (23.7 / 23.7 / 35.55 N m) and
# speed (30.1 / 30.1 / 20.06 rad/s) limits come from the URDF.
name: go1
urdf: package://example-robot-data/robots/go1_description/urdf/go1.urdf
# The URDF's root link (a massless marker; the trunk is welded to it at its origin).
base_link: base
joint_names: [FL_hip_joint, FL_thigh_joint, FL_calf_joint,
              FR_hip_joint, FR_thigh_joint, FR_calf_joint,
              RL_hip_joint, RL_thigh_joint, RL_calf_joint,
              RR_hip_joint, RR_thigh_joint, RR_calf_joint]
foot_links: [FL_foot, FR_foot, RL_foot, RR_foot]
# Feet: the URDF's 0.02 m collision spheres; the base: its trunk box.  The hip,
# thigh and rotor collision shapes are dropped, and the contact gets Drake's
# point-contact properties.
replace_collisions: true
# Chosen: 0.30 m, the height Unitree's controllers stand Go1 at (hips at about
# 70 % of the 0.426 m leg).
nominal_height: 0.30
# Chosen: the URDF has no reflected rotor inertia (its rotors are bodies welded to
# the links).  Panther's Table 2.2 J_out (1.40e-3, 1.19e-3, 1.06e-3 kg m^2) scaled by
# m l^2 (mass times squared leg length), rounded.
rotor_inertia: [0.0077, 0.0065, 0.0058]
