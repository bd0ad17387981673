"""`dvc exp run -S synth.seed=7` on a clone of this repository (small frames to stay fast)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from egoaero.config import CONF_DIR

pytestmark = pytest.mark.e2e
REPO = CONF_DIR.parent


def _sh(cmd: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_dvc_exp_run_with_a_seed_override(tmp_path):
    if subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True).returncode != 0:
        pytest.skip("not a git checkout with commits")
    clone = tmp_path / "clone"
    bin_dir = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "DVC_NO_ANALYTICS": "1",
           "GIT_AUTHOR_NAME": "ci", "GIT_AUTHOR_EMAIL": "ci@example.org",
           "GIT_COMMITTER_NAME": "ci", "GIT_COMMITTER_EMAIL": "ci@example.org"}
    _sh(["git", "clone", "-q", str(REPO), str(clone)], tmp_path, env)
    small = ["-S", "synth.frames=12", "-S", "synth.width=160", "-S", "synth.height=120", "-S", "synth.focal=150"]
    _sh([str(bin_dir / "dvc"), "exp", "run", "-S", "synth.seed=7", *small], clone, env)
    import yaml

    params = yaml.safe_load((clone / "params.yaml").read_text())
    assert params["synth"]["seed"] == 7 and params["synth"]["frames"] == 12
    for name in params["sequences"]:
        metrics = json.loads((clone / "runs" / name / "metrics.json").read_text())
        assert metrics["timing"]["ingest_s"] > 0
        meta = yaml.safe_load((clone / "data" / name / "meta.yaml").read_text())
        assert "seed=7" in meta["source"] or "seed=8" in meta["source"] or "seed=9" in meta["source"]
