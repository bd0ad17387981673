"""EgoAERO: one egocentric RGB-D demonstration to a dexterous robot policy, without object CAD."""

__version__ = "0.1.0"
