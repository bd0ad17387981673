"""Reads a simulation task directory written by the build_task stage (format egoaero.robot.task.TASK_FORMAT)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from egoaero.io.errors import SequenceError
from egoaero.robot.task import TASK_FORMAT, TASK_REFERENCE_KEYS


@dataclass(frozen=True)
class Task:
    """A task: its directory, the task.json header and the reference arrays (egoaero.robot.task)."""

    root: Path
    header: dict[str, Any]
    reference: dict[str, np.ndarray]

    @property
    def frames(self) -> int:
        return int(self.header["frames"])

    @property
    def fps(self) -> float:
        return float(self.header.get("fps") or 30.0)

    def path(self, relative: str) -> Path:
        return self.root / relative


def read_task(root: Path) -> Task:
    """The task in directory `root`; one clear error naming the file when something is missing or inconsistent."""
    root = Path(root)
    head = root / "task.json"
    if not head.is_file():
        raise SequenceError(head, "missing: not a task directory (build it with the build_task stage)")
    try:
        header = json.loads(head.read_text())
    except json.JSONDecodeError as err:
        raise SequenceError(head, f"not valid JSON ({err})") from None
    if header.get("format") != TASK_FORMAT:
        raise SequenceError(head, f"format must be {TASK_FORMAT}, got {header.get('format')!r}")
    if header.get("usable") is False:
        raise SequenceError(head, f"the task is marked unusable: {header.get('reason')}")
    mount = np.asarray(header.get("robot", {}).get("root_frame", []), float)
    if mount.shape != (4, 4):
        raise SequenceError(head, "robot.root_frame must be a 4x4 pose (the articulation's mount, table frame); "
                                  "rebuild the task with the build_task stage")
    ref_path = root / header.get("reference", "reference.npz")
    if not ref_path.is_file():
        raise SequenceError(ref_path, "missing: the task's reference arrays")
    with np.load(ref_path) as data:
        missing = [k for k in TASK_REFERENCE_KEYS if k not in data.files]
        if missing:
            raise SequenceError(ref_path, f"missing arrays: {', '.join(missing)}")
        reference = {k: data[k] for k in data.files}
    T = int(header["frames"])
    bad = [k for k in TASK_REFERENCE_KEYS if len(reference[k]) != T]
    if bad:
        raise SequenceError(ref_path, f"arrays without {T} frames: {', '.join(bad)}")
    for rel in [header["object"]["visual"], *header["object"]["collision"]]:
        if not (root / rel).is_file():
            raise SequenceError(root / rel, "missing: named by task.json")
    return Task(root=root, header=header, reference=reference)
