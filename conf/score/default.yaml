# Ground-truth comparison (`egoaero eval`, DVC stage `score`): thresholds of the metrics contract.
auc_max_distance: 0.1     # metres: ADD/ADD-S AUC over 0-10 cm, as YCB-Video
mesh_samples: 20000
mesh_seed: 0
fscore_threshold: 0.005   # metres (fscore_5mm)
contact_tolerance: 0.002  # metres: a finger within this gap counts as in contact
policy:
  rot_deg: 30.0
  trans_cm: 3.0
  joint_cm: 8.0
  fingertip_cm: 6.0
