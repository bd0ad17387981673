"""Where things live inside a run directory: one folder per stage, each with its stage.json record."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["STAGE_RECORD", "RunLayout"]

STAGE_RECORD = "stage.json"


@dataclass(frozen=True)
class RunLayout:
    """Paths inside a run directory ``root``: ``root/<stage>/...``, with ``root/<stage>/stage.json`` holding the
    stage's record (wall seconds, frames per second) that `egoaero eval` reads."""

    root: Path

    def __init__(self, root: str | Path) -> None:
        object.__setattr__(self, "root", Path(root))

    def stage_dir(self, name: str) -> Path:
        """root/<name>/, the folder holding that stage's outputs."""
        if not name or name in (".", "..") or "/" in name or "\\" in name:
            raise ValueError(f"stage name {name!r} must be a single folder name")
        return self.root / name

    def stage_record_path(self, name: str) -> Path:
        """root/<name>/stage.json."""
        return self.stage_dir(name) / STAGE_RECORD

    def recorded_stages(self) -> list[str]:
        """Names of the stages that have a stage.json in this run, sorted."""
        if not self.root.is_dir():
            return []
        return sorted(path.parent.name for path in self.root.glob(f"*/{STAGE_RECORD}"))
