# @package _global_
# Table 1 row "Only Hand Pose": stage I alone, no object state and no object supervision.
experiment_name: only_hand_pose
policy:
  kind: tracking
