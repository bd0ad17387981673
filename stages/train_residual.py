"""DVC stage `train_residual`: stage II of the two-stage residual policy learning -- PPO on a bounded residual on top
of the frozen stage I policy, rewarded for the hand (after the residual), the object's trajectory, the reference's
contacts and a small residual; resumes a killed run from its last checkpoint."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("train_residual", __doc__)
