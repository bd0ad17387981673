"""DVC stage `ego_motion`: the camera trajectory (visual keyframe odometry with KISS-ICP, or KISS-ICP alone by
`slam.method`) with hand and object masked out, and the table plane."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("ego_motion", __doc__)
