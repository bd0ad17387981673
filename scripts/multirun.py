"""The pipeline as a Hydra app, for sweeps without DVC (Hydra multiruns), e.g. the paper's Table 1:

    python scripts/multirun.py -m +experiment=retarget_only,only_hand_pose,no_contact_opt,full,with_cad
    python scripts/table1.py --multirun multirun/<date>/<time>     # one table over the sweep's jobs

Every job composes conf/ with its overrides (any key: `-m policy.ppo.total_steps=60000,120000`), runs each
sequence of `sequences` (conf/data; paths relative to the repository root) through the pipeline into its own
output directory, `<job>/runs/<sequence>/`, and scores it there (`metrics.json`, the metrics contract). The
sequences must exist: `make demo` (or `dvc repro synth`) writes the built-in demos; recordings of your own are
added under `sequences` (or swapped in: `~sequences '+sequences={mine: {path: /data/rec1}}'`). `+until=<stage>`
stops each job after that stage. DVC experiments remain the cached,
shareable path (`dvc exp run --queue -S +experiment=<row>`); this one trades the cache for Hydra's launchers.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from egoaero.cli_support import fail_on_user_error  # noqa: E402
from egoaero.config import CONF_DIR  # noqa: E402
from egoaero.io import Sequence, SequenceError, atomic_write_json  # noqa: E402
from egoaero.pipeline import outputs, run_sequence  # noqa: E402
from egoaero.pipeline.score import score  # noqa: E402


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    params = OmegaConf.to_container(cfg, resolve=True)
    until = params.pop("until", None)
    job = Path(HydraConfig.get().runtime.output_dir)
    with fail_on_user_error("multirun"):
        for name, item in params["sequences"].items():
            seq = Path(item["path"])
            seq = seq if seq.is_absolute() else ROOT / seq
            if not seq.is_dir():
                raise SequenceError(seq, "missing: run `make demo` (or `dvc repro synth`) first, or point "
                                         "`sequences` at recordings of your own")
            Sequence.open(seq)  # the sequence contract's own checks (meta.yaml is optional), before any output
            run = job / "runs" / name
            print(f"[{params.get('experiment_name')}] {name}", flush=True)
            run_sequence(seq, run, params, until=until)
            atomic_write_json(run / outputs.METRICS, score(seq, run, params))


if __name__ == "__main__":
    main()
