"""DVC stage `assemble`: the hand-object demo in the table frame (demo.npz + demo.json), the interface to contact
optimization, quality assessment and retargeting."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("assemble", __doc__)
