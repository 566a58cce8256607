"""Robot parameters (Table 2.1, 2.2), analytic kinematics and URDF models."""
