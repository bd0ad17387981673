# @package _global_
# Table 1 row "with object CAD": the full method on the oracle object (gt/ mesh and poses) instead of the
# asset-free tracking and reconstruction; asset-free should stay within 5 SR points of it.
experiment_name: with_cad
tracker:
  method: gt
recon:
  method: cad
policy:
  kind: residual
