"""Ego-motion: the head-mounted camera's trajectory from RGB-D (visual keyframe odometry with KISS-ICP), and
the table frame the demo is expressed in."""
