"""panther_drake: the Panther quadruped, RF-MPC and jumping planners on Drake.

The package implements the dissertation "Optimization-based control and
planning for highly dynamic legged locomotion in complex environments" (Y.
Ding) as Drake systems and MathematicalPrograms.  Equation and table numbers in
docstrings and comments refer to that text.
"""

__version__ = "0.1.0"
