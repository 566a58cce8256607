"""The robots' URDF models and their ``package.xml`` (found as
``package://panther_drake/models/<file>``, see :mod:`panther_drake.robots.loading`)."""
