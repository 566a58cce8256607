"""Dynamics cores: the single-rigid-body model (3.8)."""
