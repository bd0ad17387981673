import numpy as np
import pytest

from egoaero.hand.model import OpenHand
from egoaero.robot.hand import robot_hand
from egoaero.robot.task import ObjectPhysics, frame_windows, task_reference


def test_frame_windows_are_half_open_runs():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 1], bool)
    assert frame_windows(m) == [[1, 3], [5, 6], [7, 8]]
    assert frame_windows(np.zeros(4, bool)) == []


def test_reference_arrays_frames_and_contacts():
    spec = robot_hand("inspire_right")
    T = 6
    joints = OpenHand().forward(np.tile(np.eye(4), (T, 1, 1)), np.zeros((T, 16, 3))).joints
    valid = np.ones(T, bool)
    valid[2] = False
    joints[2] = np.nan
    gaps = np.full((T, 5), 0.01)
    gaps[:, 0] = 0.001
    gaps[4, 1] = -0.004  # penetrating counts as touching
    ref = task_reference(joints, valid, np.tile(np.eye(4), (T, 1, 1)), np.ones(T, bool), np.zeros((T, 14)),
                         np.tile(np.eye(4), (T, 1, 1)), np.ones(T, bool), np.ones(T, bool), gaps, 0.002, spec)
    assert ref["human_keypoints"].shape == (T, 5 + len(spec.keypoint_links), 3)
    np.testing.assert_array_equal(ref["human_tips"][0], joints[0, [4, 8, 12, 16, 20]])
    assert np.isnan(ref["wrist_poses"][2]).all() and np.isfinite(ref["wrist_poses"][0]).all()
    np.testing.assert_allclose(ref["wrist_poses"][0][:3, :3].T @ ref["wrist_poses"][0][:3, :3], np.eye(3), atol=1e-12)
    fc = ref["finger_contact"]
    assert fc[:, 0].tolist() == [True, True, False, True, True, True] and fc[4, 1] and not fc[0, 1]


def test_object_physics():
    phys = ObjectPhysics()
    assert phys.mass(0.0005) == pytest.approx(0.2)
    assert phys.mass(1e-7) == phys.min_mass
    with pytest.raises(ValueError, match="density"):
        ObjectPhysics(density=0.0)


def test_finger_contact_runs_are_cleaned_of_flicker():
    """A per-frame gap around the tolerance flickers: short breaks are bridged, one-frame touches dropped."""
    spec = robot_hand("inspire_right")
    T = 20
    joints = OpenHand().forward(np.tile(np.eye(4), (T, 1, 1)), np.zeros((T, 16, 3))).joints
    gaps = np.full((T, 5), 0.01)
    gaps[2:14, 0] = 0.001
    gaps[[5, 6, 9], 0] = 0.003   # the thumb flickers off for 2 frames, then 1
    gaps[17, 1] = 0.001          # the index touches on one frame only
    eye = np.tile(np.eye(4), (T, 1, 1))
    ref = task_reference(joints, np.ones(T, bool), eye, np.ones(T, bool), np.zeros((T, 14)), eye, np.ones(T, bool),
                         np.ones(T, bool), gaps, 0.002, spec, contact_bridge=4, min_contact_frames=3)
    fc = ref["finger_contact"]
    assert np.flatnonzero(fc[:, 0]).tolist() == list(range(2, 14))
    assert not fc[:, 1].any()
    raw = task_reference(joints, np.ones(T, bool), eye, np.ones(T, bool), np.zeros((T, 14)), eye, np.ones(T, bool),
                         np.ones(T, bool), gaps, 0.002, spec)["finger_contact"]
    assert raw[:, 0].sum() == 9 and raw[17, 1]
