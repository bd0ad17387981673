"""DVC stage `train_tracking`: stage I of the two-stage residual policy learning -- PPO on bounded corrections around
the retargeted reference, rewarded for tracking the human hand (wrist, finger keypoints, smoothness); resumes a
killed run from its last checkpoint."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("train_tracking", __doc__)
