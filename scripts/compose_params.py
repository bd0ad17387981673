"""Write params.yaml as DVC's Hydra composition does (for `dvc repro`; `dvc exp run` composes it itself)."""

import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from egoaero.config import compose  # noqa: E402

if __name__ == "__main__":
    Path("params.yaml").write_text(yaml.safe_dump(compose(sys.argv[1:]), sort_keys=False))
    print("params.yaml composed from conf/")
