# The EgoAERO DAG. Parameters come from params.yaml, which DVC composes from conf/ (hydra.enabled) on
# `dvc exp run`; `make params` composes it for `dvc repro`. Later stages insert themselves before `score`.
stages:
  synth:
    foreach: ${synth_sequences}
    do:
      cmd: python stages/synth.py --name ${key} --out data/${key}
      deps:
        - stages/synth.py
        - egoaero/synth
        - egoaero/hand
        - egoaero/geometry
        - egoaero/io
      params:
        - synth
        - synth_sequences.${key}
      outs:
        - data/${key}
  ingest:
    foreach: ${sequences}
    do:
      cmd: python stages/ingest.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - stages/ingest.py
        - egoaero/io
        - egoaero/pipeline/ingest.py
      params:
        - ingest
      outs:
        - runs/${key}/ingest
  hand:
    foreach: ${sequences}
    do:
      cmd: python stages/hand.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/ingest
        - stages/hand.py
        - egoaero/hand
        - egoaero/geometry
        - egoaero/pipeline/hand.py
        - egoaero/timeline.py
      params:
        - hand
      outs:
        - runs/${key}/hand
  ego_motion:
    foreach: ${sequences}
    do:
      cmd: python stages/ego_motion.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/ingest
        - stages/ego_motion.py
        - egoaero/slam
        - egoaero/geometry
        - egoaero/object/coarse.py
        - egoaero/pipeline/ego_motion.py
        - egoaero/timeline.py
      params:
        - slam
      outs:
        - runs/${key}/ego_motion
  track_object:
    foreach: ${sequences}
    do:
      cmd: python stages/track_object.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/ingest
        - runs/${key}/ego_motion
        - runs/${key}/hand
        - stages/track_object.py
        - egoaero/object
        - egoaero/geometry
        - egoaero/pipeline/track_object.py
        - egoaero/pipeline/ego_motion.py
      params:
        - tracker
      outs:
        - runs/${key}/track_object
  reconstruct_object:
    foreach: ${sequences}
    do:
      cmd: python stages/reconstruct_object.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/hand
        - runs/${key}/track_object
        - stages/reconstruct_object.py
        - egoaero/recon
        - egoaero/object
        - egoaero/pipeline/reconstruct_object.py
      params:
        - recon
        - tracker.observation
      outs:
        - runs/${key}/reconstruct_object
  assemble:
    foreach: ${sequences}
    do:
      cmd: python stages/assemble.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/hand
        - runs/${key}/ego_motion
        - runs/${key}/track_object
        - runs/${key}/reconstruct_object
        - stages/assemble.py
        - egoaero/demo
        - egoaero/slam/table.py
        - egoaero/io/demo.py
        - egoaero/pipeline/assemble.py
        - egoaero/pipeline/ego_motion.py
      params:
        - assemble
      outs:
        - runs/${key}/assemble
  contact_opt:
    foreach: ${sequences}
    do:
      cmd: python stages/contact_opt.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/assemble
        - runs/${key}/reconstruct_object
        - stages/contact_opt.py
        - egoaero/contact
        - egoaero/pipeline/contact_opt.py
        - egoaero/timeline.py
      params:
        - contact
      outs:
        - runs/${key}/contact_opt
  quality:
    foreach: ${sequences}
    do:
      cmd: python stages/quality.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/assemble
        - runs/${key}/contact_opt
        - runs/${key}/track_object
        - runs/${key}/reconstruct_object
        - stages/quality.py
        - egoaero/quality
        - egoaero/contact/gaps.py
        - egoaero/pipeline/quality.py
        - egoaero/timeline.py
      params:
        - quality
      outs:
        - runs/${key}/quality
  retarget:
    foreach: ${sequences}
    do:
      cmd: python stages/retarget.py ${item.path} runs/${key}
      deps:
        - runs/${key}/contact_opt
        - runs/${key}/reconstruct_object
        - stages/retarget.py
        - egoaero/robot
        - egoaero/pipeline/retarget.py
      params:
        - robot
      outs:
        - runs/${key}/retarget
  build_task:
    foreach: ${sequences}
    do:
      cmd: python stages/build_task.py ${item.path} runs/${key}
      deps:
        - runs/${key}/contact_opt
        - runs/${key}/retarget
        - runs/${key}/reconstruct_object
        - stages/build_task.py
        - egoaero/robot
        - egoaero/pipeline/build_task.py
      params:
        - robot
      outs:
        - runs/${key}/build_task
  train_tracking:
    foreach: ${sequences}
    do:
      cmd: python stages/train_tracking.py ${item.path} runs/${key}
      deps:
        - runs/${key}/build_task
        - stages/train_tracking.py
        - egoaero/robot
        - egoaero/policy
        - egoaero/pipeline/train_policy.py
      params:
        - robot.env
        - policy
      outs:
        - runs/${key}/train_tracking
  train_residual:
    foreach: ${sequences}
    do:
      cmd: python stages/train_residual.py ${item.path} runs/${key}
      deps:
        - runs/${key}/build_task
        - runs/${key}/train_tracking
        - stages/train_residual.py
        - egoaero/robot
        - egoaero/policy
        - egoaero/pipeline/train_policy.py
      params:
        - robot.env
        - policy
      outs:
        - runs/${key}/train_residual
  evaluate:
    foreach: ${sequences}
    do:
      cmd: python stages/evaluate.py ${item.path} runs/${key}
      deps:
        - runs/${key}/build_task
        - runs/${key}/train_tracking
        - runs/${key}/train_residual
        - egoaero/policy
        - stages/evaluate.py
        - egoaero/robot
        - egoaero/pipeline/evaluate.py
        - egoaero/metrics/policy.py
      params:
        - robot
        - policy
        - score.policy
      outs:
        - runs/${key}/evaluate
  score:
    foreach: ${sequences}
    do:
      cmd: python stages/score.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/ingest
        - runs/${key}/track_object
        - runs/${key}/reconstruct_object
        - runs/${key}/hand
        - runs/${key}/ego_motion
        - runs/${key}/assemble
        - runs/${key}/contact_opt
        - runs/${key}/quality
        - runs/${key}/retarget
        - runs/${key}/evaluate
        - stages/score.py
        - egoaero/pipeline/score.py
        - egoaero/metrics
      params:
        - score
      metrics:
        - runs/${key}/metrics.json:
            cache: false
