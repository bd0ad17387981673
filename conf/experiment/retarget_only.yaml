# @package _global_
# Table 1 row "retarget-only": the retargeted trajectory replayed open loop (no learning): the peer to beat.
experiment_name: retarget_only
policy:
  kind: replay
