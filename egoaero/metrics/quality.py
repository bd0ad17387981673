"""Quality-assessment block: the report's collection decision and score, validated."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

DECISIONS: tuple[str, ...] = ("accept", "repairable", "recapture")


def quality_metrics(report: Mapping[str, object]) -> dict[str, str | float]:
    """The contract's quality block, passed through from a quality report.

    Args:
        report: mapping with ``decision`` (one of :data:`DECISIONS`) and
            ``score`` (the paper's Q, a number in [0, 1]); other keys are ignored.

    Returns:
        decision, score.
    """
    for key in ("decision", "score"):
        if key not in report:
            raise ValueError(f"quality report has no {key!r}")
    decision = report["decision"]
    if decision not in DECISIONS:
        raise ValueError(f"quality decision must be one of {DECISIONS}, got {decision!r}")
    score = report["score"]
    if isinstance(score, bool) or not isinstance(score, (int, float, np.number)):
        raise ValueError(f"quality score must be a number, got {score!r}")
    score = float(score)
    if not 0.0 <= score <= 1.0:
        raise ValueError(f"quality score must lie in [0, 1], got {score}")
    return {"decision": str(decision), "score": score}
