"""Adaptive contact optimization (paper appendix "Details of Adaptive Contact Optimization") and the hand-object
distances it and quality assessment share."""
