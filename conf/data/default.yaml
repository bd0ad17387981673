# @package _global_
# Sequences the pipeline runs on (DVC `foreach`). `path` is a sequence directory in the egoaero-seq/1 format;
# bring your own recordings by adding entries here (they enter at `ingest`).
sequences:
  demo_mug:
    path: data/demo_mug
  demo_bottle:
    path: data/demo_bottle
  demo_box:
    path: data/demo_box
# Sequences the `synth` stage generates (their paths above point at its outputs). seed_offset is added to
# synth.seed, so `dvc exp run -S synth.seed=7` re-draws every demo.
synth_sequences:
  demo_mug:
    object: mug
    motion: pick_place
    hard: false
    seed_offset: 0
  demo_bottle:
    object: bottle
    motion: pour
    hard: false
    seed_offset: 1
  demo_box:
    object: box
    motion: push
    hard: true
    seed_offset: 2
