# @package _global_
# Table 1 row "w/o Adaptive Contact Optimization": the full two-stage policy on the demo without contact_opt.
experiment_name: no_contact_opt
contact:
  enabled: false
policy:
  kind: residual
