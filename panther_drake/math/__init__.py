"""Math cores: SO(3) (Chapter 3) and Bezier curves (Appendix A)."""
