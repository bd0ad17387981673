"""`egoaero eval` / stage score: the contact and retarget blocks from the run's npz reports."""

from pathlib import Path

import numpy as np
import pytest

from egoaero.config import compose
from egoaero.io import SequenceMeta, SequenceWriter
from egoaero.pipeline import outputs
from egoaero.pipeline.score import score


@pytest.fixture(scope="module")
def params():
    return compose(["score.contact_tolerance=0.002"])


@pytest.fixture()
def seq(tmp_path):
    """A 4-frame sequence without gt/: these blocks compare the run with itself."""
    path = tmp_path / "seq"
    with SequenceWriter(path, SequenceMeta()) as w:
        w.write_K(np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]]))
        for t in range(4):
            w.write_frame(f"{t:06d}", np.zeros((48, 64, 3), np.uint8), np.full((48, 64), 0.6))
    return path


def _save(run: Path, rel: str, **arrays) -> None:
    (run / rel).parent.mkdir(parents=True, exist_ok=True)
    np.savez(run / rel, **arrays)


def _contact_report() -> dict[str, np.ndarray]:
    gaps_before = np.full((4, 5), 0.02)
    gaps_before[1, [0, 1]] = 0.0  # thumb + index touch: contact
    gaps_before[2, 0], gaps_before[2, 2] = 0.0, 0.01  # the opposing middle finger floats
    gaps_before[3, 0] = 0.01  # the thumb floats
    gaps_after = np.full((4, 5), 0.02)
    gaps_after[1:, 0] = -0.001  # light penetration counts as contact
    gaps_after[[1, 2, 3], [1, 2, 1]] = 0.001
    gaps_after[0] = np.nan  # no hand
    wrist_after = np.zeros((4, 3))
    wrist_after[2] = [0.003, 0.004, 0.0]  # 5 mm
    wrist_after[3] = np.nan
    return dict(gaps_before=gaps_before, gaps_after=gaps_after, grasp=np.array([False, True, True, True]),
                opposing_finger=np.array([0, 1, 2, 1]), penetration_after=np.array([0.0, 0.001, np.nan, 0.0015]),
                wrist_before=np.zeros((4, 3)), wrist_after=wrist_after)


def _retarget_report() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    human_tips = rng.normal(0, 0.1, (4, 5, 3))
    robot_tips = human_tips + np.array([1, 2, 3, 4, 5])[None, :, None] * [0.001, 0.0, 0.0]  # 1..5 mm per tip
    human_kp = rng.normal(0, 0.1, (4, 21, 3))
    robot_kp = human_kp + [0.0, 0.0, 0.002]  # 2 mm everywhere
    robot_kp[1] += 1.0  # a 1 m error on a frame marked invalid
    robot_tips[3, 0] = np.nan  # a frame with a missing position is skipped
    return dict(robot_tips=robot_tips, human_tips=human_tips, robot_keypoints=robot_kp, human_keypoints=human_kp,
                valid=np.array([True, False, True, True]))


def test_contact_and_retarget_blocks_have_the_known_values(seq, tmp_path, params):
    run = tmp_path / "run"
    _save(run, outputs.CONTACT_REPORT, **_contact_report())
    _save(run, outputs.RETARGET_REPORT, **_retarget_report())
    m = score(seq, run, params)
    assert m["contact"] == pytest.approx({"grasp_frames": 3, "contact_ratio_before": 1 / 3, "contact_ratio_after": 1.0,
                                          "penetration_mm_max_after": 1.5, "wrist_shift_mm_max": 5.0})
    assert m["retarget"] == pytest.approx({"tip_err_mm_median": 3.0, "keypoint_err_mm_median": 2.0})
    assert set(m) == {"contact", "retarget", "timing"}


def test_blocks_are_absent_without_reports_and_valid_is_optional(seq, tmp_path, params):
    run = tmp_path / "run"
    run.mkdir()
    assert "contact" not in score(seq, run, params) and "retarget" not in score(seq, run, params)
    report = _retarget_report()
    del report["valid"]
    report["robot_keypoints"][1] -= 1.0
    _save(run, outputs.RETARGET_REPORT, **report)
    assert score(seq, run, params)["retarget"] == pytest.approx({"tip_err_mm_median": 3.0,
                                                                 "keypoint_err_mm_median": 2.0})


def test_a_report_missing_an_array_is_one_line_naming_file_and_key(seq, tmp_path, params):
    run = tmp_path / "run"
    report = _contact_report()
    del report["opposing_finger"]
    _save(run, outputs.CONTACT_REPORT, **report)
    with pytest.raises(ValueError, match=r"contact_report\.npz: missing array\(s\) opposing_finger") as err:
        score(seq, run, params)
    assert "\n" not in str(err.value)
    (run / outputs.CONTACT_REPORT).write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"contact_report\.npz: unreadable"):
        score(seq, run, params)
    (run / outputs.CONTACT_REPORT).unlink()
    _save(run, outputs.RETARGET_REPORT, **{**_retarget_report(), "human_tips": np.zeros((4, 4, 3))})
    with pytest.raises(ValueError, match=r"retarget_report\.npz: robot and human must have the same shape"):
        score(seq, run, params)
