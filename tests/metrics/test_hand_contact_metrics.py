import numpy as np
import pytest

from egoaero.metrics import contact_metrics, hand_metrics
from egoaero.metrics.contact import grasp_contact
from egoaero.metrics.hand import mpjpe_m

TOL = 0.005  # contact tolerance used by these tests, metres


def _joints(n=20, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal([0.0, 0.0, 0.5], 0.05, (n, 21, 3))


def test_hand_identical_is_zero():
    gt = _joints()
    m = hand_metrics(gt, gt, gt, valid_before=None, valid_after=None)
    assert m == {"root_err_mm_before": 0.0, "root_err_mm_after": 0.0, "mpjpe_mm": 0.0}


def test_hand_known_offsets_and_masks():
    gt = _joints()
    n = gt.shape[0]
    before = gt + np.array([0.0, 0.0, 0.03])  # 3 cm depth error of the whole hand
    after = gt.copy()
    after[:, 0] += np.array([0.004, 0.0, 0.0])  # only the wrist 4 mm off after correction
    valid_before = np.ones(n, dtype=bool)
    valid_before[:5] = False
    before[:5] = np.nan  # masked frames may hold anything
    gt_missing = gt.copy()
    gt_missing[-1] = np.nan  # an unannotated frame is skipped
    m = hand_metrics(before, after, gt_missing, valid_before=valid_before, valid_after=None)
    assert m["root_err_mm_before"] == pytest.approx(30.0, abs=1e-9)
    assert m["root_err_mm_after"] == pytest.approx(4.0, abs=1e-9)
    assert m["mpjpe_mm"] == pytest.approx(4.0 / 21.0, abs=1e-9)
    # Root-relative MPJPE removes a whole-hand offset entirely.
    assert mpjpe_m(before, gt, valid_before, root_relative=True) == pytest.approx(0.0, abs=1e-12)
    assert mpjpe_m(before, gt, valid_before, root_relative=False) == pytest.approx(0.03, abs=1e-12)
    none = hand_metrics(before, after, gt, valid_before=np.zeros(n, bool), valid_after=np.zeros(n, bool))
    assert none == {"root_err_mm_before": None, "root_err_mm_after": None, "mpjpe_mm": None}


def _contact_case():
    # 6 frames, grasp on frames 1..4. Fingers: thumb, index, middle, ring, little.
    far = 0.03
    before = np.full((6, 5), far)
    after = np.full((6, 5), far)
    opposing = np.array([-1, 1, 2, 2, 1, -1])
    grasp = np.array([False, True, True, True, True, False])
    before[1, [0, 1]] = [0.004, 0.002]  # contact
    before[2, [0, 2]] = [0.004, 0.008]  # opposing finger floating
    after[1:5, 0] = 0.001
    after[1, 1] = -0.001  # light penetration still counts as contact
    after[2, 2] = 0.0
    after[3, 2] = 0.0049
    after[4, 1] = 0.02  # index floating in frame 4
    after[3, 1] = 0.0  # not the opposing finger in frame 3: ignored
    penetration = np.zeros((6, 3))
    penetration[1, 2] = 0.0012
    wrist_b = np.zeros((6, 3))
    wrist_a = np.zeros((6, 3))
    wrist_a[2] = [0.003, 0.004, 0.0]  # 5 mm shift
    wrist_a[3] = [0.0, 0.0, 0.002]
    return before, after, grasp, opposing, penetration, wrist_b, wrist_a


def test_contact_known_values():
    before, after, grasp, opposing, pen, wb, wa = _contact_case()
    m = contact_metrics(before, after, grasp, opposing, pen, wb, wa, contact_tolerance=TOL)
    assert m["grasp_frames"] == 4
    assert m["contact_ratio_before"] == pytest.approx(0.25)
    assert m["contact_ratio_after"] == pytest.approx(0.75)
    assert m["penetration_mm_max_after"] == pytest.approx(1.2)
    assert m["wrist_shift_mm_max"] == pytest.approx(5.0)
    np.testing.assert_array_equal(
        grasp_contact(after[grasp], opposing[grasp], contact_tolerance=TOL), [True, True, True, False]
    )


def test_contact_identical_is_zero_and_no_grasp_is_none():
    before, _, grasp, opposing, _, wb, _ = _contact_case()
    m = contact_metrics(before, before, grasp, opposing, np.zeros(6), wb, wb, contact_tolerance=TOL)
    assert m["penetration_mm_max_after"] == 0.0 and m["wrist_shift_mm_max"] == 0.0
    assert m["contact_ratio_before"] == m["contact_ratio_after"]
    no_grasp = np.zeros(6, bool)
    m = contact_metrics(before, before, no_grasp, opposing, np.zeros(6), wb, wb, contact_tolerance=TOL)
    assert m["grasp_frames"] == 0 and m["contact_ratio_after"] is None


def test_contact_rejects_thumb_as_opposing_finger():
    before, after, grasp, opposing, pen, wb, wa = _contact_case()
    opposing = opposing.copy()
    opposing[2] = 0
    with pytest.raises(ValueError):
        contact_metrics(before, after, grasp, opposing, pen, wb, wa, contact_tolerance=TOL)
    with pytest.raises(ValueError):
        contact_metrics(before, after, grasp, _contact_case()[3], -pen - 1e-3, wb, wa, contact_tolerance=TOL)
