"""DVC stage `track_object`: the object's 6-DoF trajectory without CAD (coarse RANSAC + keyframe memory pool +
local pose graph), or a baseline chosen by `tracker.method`."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("track_object", __doc__)
