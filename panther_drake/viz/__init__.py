"""Meshcat helpers and plots."""
