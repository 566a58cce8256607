"""State and contact estimation: the momentum residual contact observer (2.18)."""
