"""Jumping planners for the planar robots (Chapters 4-5) and their shared data types."""
