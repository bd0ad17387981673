"""The paper's Table 1 from this repository's DVC experiments (or from run directories): one comparison table,
Markdown + JSON, with E_r, E_t, E_j, E_ft and SR per experiment row (conf/experiment/).

    dvc exp run --queue -S '+experiment=full' -S '+experiment=only_hand_pose' ...   (one experiment per row)
    dvc exp run --run-all
    python scripts/table1.py --out table1          # every experiment dvc exp show lists, by experiment_name
    python scripts/table1.py --out t --runs full=runs_full only_hand_pose=runs_hand   # or <row>=<runs dir>
    python scripts/table1.py --out t --multirun multirun/<date>/<time>   # or a Hydra sweep (scripts/multirun.py)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from egoaero.io import atomic_write_json, atomic_write_text  # noqa: E402
from egoaero.metrics.table import markdown, table_rows  # noqa: E402


def _from_dvc() -> dict[str, dict[str, dict]]:
    """{experiment_name: {demo: policy block}} over the workspace, its baseline and every experiment."""
    shown = json.loads(subprocess.run([sys.executable, "-m", "dvc", "exp", "show", "--json"], check=True,
                                      capture_output=True, text=True).stdout)
    entries = []
    for commit in shown:
        entries.append(commit)
        for exp in commit.get("experiments") or []:
            entries.extend(exp.get("revs") or [])
    blocks: dict[str, dict[str, dict]] = {}
    for e in entries:
        data = e.get("data") or {}
        params = ((data.get("params") or {}).get("params.yaml") or {}).get("data") or {}
        name = params.get("experiment_name")
        if not name or name == "default":
            continue
        for path, m in (data.get("metrics") or {}).items():
            block = (m.get("data") or {}).get("policy")
            if block:
                blocks.setdefault(name, {})[Path(path).parent.name] = block
    return blocks


def _from_runs(pairs: list[str]) -> dict[str, dict[str, dict]]:
    blocks: dict[str, dict[str, dict]] = {}
    for pair in pairs:
        name, _, root = pair.partition("=")
        if not root:
            raise SystemExit(f"--runs takes <row>=<runs directory>, got '{pair}'")
        _add_runs(blocks, name, Path(root))
    return blocks


def _from_multirun(sweep: Path) -> dict[str, dict[str, dict]]:
    """{experiment_name: {demo: policy block}} over the jobs of a Hydra sweep directory (scripts/multirun.py)."""
    import yaml

    blocks: dict[str, dict[str, dict]] = {}
    for config in sorted(sweep.glob("*/.hydra/config.yaml")):
        job = config.parent.parent
        name = (yaml.safe_load(config.read_text()) or {}).get("experiment_name") or job.name
        _add_runs(blocks, name, job / "runs")
    return blocks


def _add_runs(blocks: dict[str, dict[str, dict]], name: str, root: Path) -> None:
    for metrics in sorted(root.glob("*/metrics.json")):
        block = json.loads(metrics.read_text()).get("policy")
        if block:
            blocks.setdefault(name, {})[metrics.parent.name] = block


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("table1"), help="writes <out>.md and <out>.json")
    ap.add_argument("--runs", nargs="*", help="<row>=<runs directory> pairs instead of the DVC experiments")
    ap.add_argument("--multirun", type=Path, help="a Hydra sweep directory of scripts/multirun.py instead")
    args = ap.parse_args()
    blocks = (_from_multirun(args.multirun) if args.multirun else _from_runs(args.runs) if args.runs
              else _from_dvc())
    if not blocks:
        raise SystemExit("no experiment with a policy block found (run the conf/experiment/ rows first)")
    rows = table_rows(blocks)
    atomic_write_json(args.out.with_suffix(".json"), {"rows": rows})
    atomic_write_text(args.out.with_suffix(".md"), markdown(rows))
    print(markdown(rows), end="")


if __name__ == "__main__":
    main()
