"""What the benchmarks share: child processes measured for wall time and peak RSS, the synthetic set generated
once and reused, the score stage's canonical-to-object alignment, means that skip missing values."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
# Objects x motions: every built-in object family, the low-texture ball included, all three motions.
DEFAULT_SET = ("mug:pick_place", "bottle:pour", "box:push", "ball:pick_place", "can:pour", "banana:pick_place",
               "tool_handle:push", "jar:pour")


def run_child(cmd: list[str]) -> tuple[float, float]:
    """Run a command to completion; return (wall seconds, the child's peak RSS in MB). Raises with the last line
    of its stderr when it fails."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read().decode() if proc.stderr else ""
    _, status, usage = os.wait4(proc.pid, 0)
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({code}): {err.strip().splitlines()[-1:]}")
    return time.perf_counter() - t0, usage.ru_maxrss / 1024


def sequence(data: Path, name: str, motion: str, hard: bool, seed: int, frames: int) -> Path:
    """The synthetic sequence `egoaero synth` makes for these settings, generated into `data` on first use."""
    path = data / f"{name}_{motion}{'_hard' if hard else ''}_s{seed}_f{frames}"
    if not (path / "meta.yaml").is_file():
        run_child([str(BIN / "egoaero"), "synth", str(path), "--seed", str(seed), "--frames", str(frames),
                   "--object", name, "--motion", motion, "--overwrite"] + (["--hard"] if hard else []))
    return path


def to_world(camera_poses: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(T,N,3) camera-frame points of each frame in the world frame, given camera-to-world poses (T,4,4)."""
    return np.einsum("tij,tvj->tvi", camera_poses[:, :3, :3], x) + camera_poses[:, None, :3, 3]


def mean(rows: list[dict], key: str) -> float | None:
    """The mean of rows[i][key] over the rows that have it (None when none does)."""
    values = [r[key] for r in rows if r.get(key) is not None]
    return round(float(np.mean(values)), 3) if values else None


def add_set_arguments(ap, what: str) -> None:
    """The arguments every benchmark over the synthetic set takes: --data, --sequences, --frames, --seed, -o."""
    from pathlib import Path as _Path

    ap.add_argument("--data", type=_Path, default=_Path("/tmp/egoaero_bench_track"))
    ap.add_argument("--sequences", nargs="+", default=list(DEFAULT_SET), help="object:motion pairs")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--seed", type=int, default=100, help="base seed; sequence i uses seed + i")
    ap.add_argument("-o", "--override", action="append", default=[], help=f"config override ({what}.key=value)")


def linked_view(seq: Path, view: Path, leave_out: tuple[str, ...]) -> Path:
    """`view`: a copy of sequence `seq` made of symlinks to its entries, minus those named in leave_out (the
    caller may add its own versions of them)."""
    if not (view / "meta.yaml").exists():
        view.mkdir(parents=True, exist_ok=True)
        for entry in seq.iterdir():
            if entry.name not in leave_out and not (view / entry.name).exists():
                (view / entry.name).symlink_to(entry.resolve())
    return view


def add_run_arguments(ap) -> None:
    """--runs (the demo runs whose build_task/ a policy bench reads) and -o config overrides."""
    ap.add_argument("--runs", nargs="+", type=Path,
                    default=[ROOT / "runs" / f"demo_{n}" for n in ("mug", "bottle", "box")])
    ap.add_argument("-o", "--override", action="append", default=[], help="config override (policy.key=value)")


def scratch_task(run: Path, scratch: Path) -> Path:
    """A scratch run holding a copy of `run`'s build_task/ (the stages write next to it, the demo stays as it is)."""
    work = Path(scratch) / run.name
    shutil.copytree(run / "build_task", work / "build_task")
    return work


def stage_child(name: str, run: Path, overrides: list[str]) -> tuple[float, float]:
    """Run pipeline stage `name` on `run` in its own process, as DVC runs it; (wall seconds, peak RSS MB)."""
    code = ("import sys; from pathlib import Path; from egoaero.config import compose; "
            "from egoaero.pipeline import run_stage; "
            f"run_stage('{name}', Path(sys.argv[1]), Path(sys.argv[2]), compose(sys.argv[3:]))")
    return run_child([sys.executable, "-c", code, str(ROOT / "data" / run.name), str(run), *overrides])
