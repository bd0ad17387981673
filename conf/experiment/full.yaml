# @package _global_
# Table 1 row "EgoAERO": asset-free object, contact-optimized demo, stage I + stage II.
experiment_name: full
policy:
  kind: residual
