"""DVC stage `contact_opt`: adaptive contact optimization of the assembled demo (bounded whole-hand translation,
local thumb/opposing-finger offsets, penetration push-back); writes the optimized demo and the contact report.
`contact.enabled=false` passes the demo through unchanged (the paper's ablation)."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("contact_opt", __doc__)
