# Unitree A1 from example-robot-data (pip install 'panther-drake[robots]').
# The URDF had its transmission tags removed (its header says so): Drake gives it
# 0 actuators, so add_actuators gives each leg joint one.  Limits (33.5 N m,
# 21 rad/s) come from the URDF's joints.
name: a1
urdf: package://example-robot-data/robots/a1_description/urdf/a1.urdf
base_link: base
joint_names: [FL_hip_joint, FL_thigh_joint, FL_calf_joint,
              FR_hip_joint, FR_thigh_joint, FR_calf_joint,
              RL_hip_joint, RL_thigh_joint, RL_calf_joint,
              RR_hip_joint, RR_thigh_joint, RR_calf_joint]
foot_links: [FL_foot, FR_foot, RL_foot, RR_foot]
add_actuators: true
replace_collisions: true
# Chosen: 0.30 m (hips at 75 % of the 0.4 m leg).
nominal_height: 0.30
# Chosen: the URDF has no reflected rotor inertia (its rotors are bodies welded to
# the links).  Panther's Table 2.2 J_out (1.40e-3, 1.19e-3, 1.06e-3 kg m^2) scaled by
# m l^2 (mass times squared leg length), rounded.
rotor_inertia: [0.0071, 0.0061, 0.0054]
