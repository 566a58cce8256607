"""Simulation: diagram builders, scenarios, terrain, metrics."""
