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
  track_object:
    foreach: ${sequences}
    do:
      cmd: python stages/track_object.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/ingest
        - stages/track_object.py
        - egoaero/object
        - egoaero/geometry
        - egoaero/pipeline/track_object.py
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
  score:
    foreach: ${sequences}
    do:
      cmd: python stages/score.py ${item.path} runs/${key}
      deps:
        - ${item.path}
        - runs/${key}/ingest
        - runs/${key}/track_object
        - runs/${key}/reconstruct_object
        - stages/score.py
        - egoaero/pipeline/score.py
        - egoaero/metrics
      params:
        - score
      metrics:
        - runs/${key}/metrics.json:
            cache: false
