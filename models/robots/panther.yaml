# Panther, the dissertation's quadruped: its URDF is generated from
# panther_drake/robots/panther.py (PantherParams, Table 2.1); this file gives only
# what the URDF does not hold.  tests/test_robot_descriptions.py checks that it
# derives the same mass and inertia as the dataclass.
name: panther
urdf: package://panther_drake/models/panther.urdf
base_link: base
joint_names: [FL_abad, FL_hip, FL_knee, FR_abad, FR_hip, FR_knee,
              HL_abad, HL_hip, HL_knee, HR_abad, HR_hip, HR_knee]
foot_links: [FL_foot, FR_foot, HL_foot, HR_foot]
# Nominal CoM height (the author's RF-MPC code; PantherParams.nominal_height).
nominal_height: 0.2
# The MPC's single rigid body keeps Table 2.1's inertia, which no rigid body has
# (Ixx + Izz < Iyy): a deliberate model mismatch (robots/panther.py).
srb_inertia: [0.026, 0.112, 0.075]
