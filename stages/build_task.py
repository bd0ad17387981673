"""DVC stage `build_task`: a self-contained simulation task directory per demo -- object visual mesh and coacd
collision parts with mass/friction, object and human-hand reference trajectories, the retargeted initialization and
the contact windows."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("build_task", __doc__)
