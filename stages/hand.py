"""DVC stage `hand`: camera-frame hand mesh and joints from the configured provider (hand.provider), with the
RGB-D global translation correction Delta p_t (hand.depth_correction)."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("hand", __doc__)
