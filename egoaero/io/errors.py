"""The one error type for malformed sequences, so callers can print it and exit 2."""

from __future__ import annotations

from pathlib import Path


class SequenceError(Exception):
    """A sequence file or folder breaks the `egoaero-seq/1` contract.

    Attributes:
        path: the offending file or directory.
        problem: one line saying what is wrong with it.

    ``str(error)`` is ``"<path>: <problem>"``, ready to print as the single line of a failed ``egoaero validate``.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        # One line, always: the CLI prints str(error) as its whole message.
        self.problem = "; ".join(line.strip() for line in str(problem).splitlines() if line.strip())
        super().__init__(self.path, self.problem)

    def __str__(self) -> str:
        return f"{self.path}: {self.problem}"

    def __reduce__(self) -> tuple[type[SequenceError], tuple[Path, str]]:
        # Keeps the error picklable across process pools despite the two-argument constructor.
        return (type(self), (self.path, self.problem))
