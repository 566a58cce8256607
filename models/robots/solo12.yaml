# ODRI Solo12 from example-robot-data (pip install 'panther-drake[robots]').
# Its URDF collides with .stl meshes, which Drake's convex hull cannot read, so the
# collision geometry is replaced by foot spheres and a body box; it declares no
# transmissions, and its limits (1000 N m, 1000 rad/s) are placeholders.
name: solo12
urdf: package://example-robot-data/robots/solo_description/robots/solo12.urdf
base_link: base_link
joint_names: [FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE,
              HL_HAA, HL_HFE, HL_KFE, HR_HAA, HR_HFE, HR_KFE]
foot_links: [FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT]
add_actuators: true
replace_collisions: true
# Chosen: the foot is a ball of about 0.016 m radius at the FOOT frame.
foot_radius: 0.016
# Chosen: a box inside the hips' span (+-0.195 m, +-0.0875 m).
body_box: [0.36, 0.15, 0.05]
# 2.7 N m: the peak joint torque of the ODRI actuator module (9:1 belt drive), as the
# Solo12 papers give it.  Chosen: 30 rad/s for the speed, well inside the motor's
# no-load speed at 24 V.
effort_limits: [2.7, 2.7, 2.7]
velocity_limits: [30.0, 30.0, 30.0]
# The usual "X" stance of Solo12: front knees backward, hind knees forward.
knee_signs: [-1, -1, 1, 1]
# Chosen: 0.24 m (hips at 75 % of the 0.32 m leg).
nominal_height: 0.24
# Chosen: Panther's Table 2.2 J_out (1.40e-3, 1.19e-3, 1.06e-3 kg m^2) scaled by
# m l^2 (mass times squared leg length), rounded; the URDF has none.
rotor_inertia: [8.5e-4, 7.2e-4, 6.4e-4]
