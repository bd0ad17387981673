"""DVC stage `retarget`: the contact-optimized human hand to the Inspire hand -- wrist from the palm frame through
a fixed hand-to-robot offset, finger joints by position retargeting over fingertips and intermediate keypoints;
writes the robot reference trajectory and the retarget report."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("retarget", __doc__)
