"""Reference trajectories of Section 3.3.5: trot (3.46), bounding, twisting jump."""

from panther_drake.reference.trot import PoseReference, Reference, TrotReference, weight_split

__all__ = ["PoseReference", "Reference", "TrotReference", "weight_split"]
