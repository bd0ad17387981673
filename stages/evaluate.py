"""DVC stage `evaluate`: roll the configured policy (policy.kind; `replay` is the retarget-only baseline) out in
the task's ManiSkill simulation over policy.seeds seeds; writes E_r, E_t, E_j, E_ft, SR and per-rollout records."""

from egoaero.cli_support import stage_script

if __name__ == "__main__":
    stage_script("evaluate", __doc__)
