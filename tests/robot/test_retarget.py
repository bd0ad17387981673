from dataclasses import replace

import numpy as np
import pytest

from egoaero.geometry.se3 import inverse
from egoaero.hand.model import OpenHand
from egoaero.robot.config import RetargetConfig
from egoaero.robot.grasp import GraspTargets
from egoaero.robot.hand import FINGERTIP_HUMAN, PALM_HUMAN, palm_frames, robot_hand
from egoaero.robot.retarget import hand_offset, retarget, root_joint_values

EXACT = RetargetConfig(temporal_weight=0.0, smoothing_window=1)


def _robot_as_human(spec, q: np.ndarray) -> np.ndarray:
    """(T,21,3) joints placed at the robot's own keypoints for configurations q (T,D)."""
    links = list(spec.palm_links) + list(spec.tip_links) + list(spec.keypoint_links)
    p = spec.tree.forward(q, links)[:, :, :3, 3]
    joints = np.repeat(p[:, :1], 21, axis=1)
    joints[:, list(PALM_HUMAN)] = p[:, :5]
    joints[:, list(FINGERTIP_HUMAN)] = p[:, 5:10]
    joints[:, list(spec.keypoint_human)] = p[:, 10:]
    return joints


def _random_q(spec, T, rng):
    tree = spec.tree
    q = np.zeros((T, len(tree.driven)))
    root = [tree.driven.index(n) for n in spec.root_joints]
    q[:, root[:3]] = rng.uniform(-0.2, 0.2, (T, 3))
    q[:, root[3:]] = rng.uniform(-1.0, 1.0, (T, 3))
    fi = [tree.driven.index(n) for n in spec.finger_joints]
    q[:, fi] = rng.uniform(tree.lower[fi], tree.upper[fi], (T, len(fi)))
    return q, fi


@pytest.mark.parametrize("name", ["inspire_right", "inspire_left"])
def test_robot_reachable_hands_are_recovered_exactly(name):
    spec = robot_hand(name)
    q, fi = _random_q(spec, 20, np.random.default_rng(1))
    res = retarget(_robot_as_human(spec, q), np.ones(20, bool), spec, EXACT)
    np.testing.assert_allclose(res.qpos[:, fi], q[:, fi], atol=1e-6)
    assert np.nanmax(res.tip_errors()) < 1e-6 and res.in_range.all()
    # the root joints put the base link where the palm frame says, through the URDF's own chain
    base = res.root_frame @ spec.tree.forward(res.qpos, [spec.base_link])[:, 0]
    np.testing.assert_allclose(base, res.base_poses, atol=1e-9)


def test_the_root_frame_keeps_the_euler_chain_away_from_gimbal_lock():
    spec = robot_hand("inspire_right")
    names = list(spec.tree.driven)
    q, fi = _random_q(spec, 20, np.random.default_rng(2))
    ry = names.index(spec.root_joints[4])
    q[:, ry] = -1.47 + 0.05 * np.sin(np.arange(20) / 3)  # the middle Euler angle near -90 deg: a locked chain
    res = retarget(_robot_as_human(spec, q), np.ones(20, bool), spec, EXACT)
    assert np.abs(res.qpos[:, ry]).max() < 0.2
    assert np.nanmax(res.tip_errors()) < 1e-6


def test_limits_hold_and_out_of_range_fingers_are_flagged():
    spec = robot_hand("inspire_right")
    q, fi = _random_q(spec, 10, np.random.default_rng(2))
    q[:, fi[2]] = -0.05  # the index nearly straight
    joints = _robot_as_human(spec, q)
    # the human index tip 5 cm beyond the robot's reach along the finger: MCP held at its open limit
    palm = palm_frames(joints[:, 0], joints[:, [5, 9, 13, 17]])
    joints[:, 8] += 0.05 * palm[:, :3, 0]
    res = retarget(joints, np.ones(10, bool), spec, EXACT)
    tree = spec.tree
    assert (res.qpos[:, fi] >= tree.lower[fi] - 1e-12).all() and (res.qpos[:, fi] <= tree.upper[fi] + 1e-12).all()
    assert not res.in_range[:, 1].all() and res.in_range[:, 4].all()


def test_invalid_frames_hold_the_nearest_valid_frame_and_are_flagged():
    spec = robot_hand("inspire_right")
    hand = OpenHand()
    T = 12
    pose = np.tile(np.eye(4), (T, 1, 1))
    pose[:, 0, 3] = np.linspace(0, 0.1, T)
    joints = hand.forward(pose, np.zeros((T, 16, 3))).joints
    valid = np.ones(T, bool)
    valid[4:6] = False
    joints[4:6] = np.nan
    res = retarget(joints, valid, spec, RetargetConfig())
    assert np.isfinite(res.qpos).all() and not res.valid[4:6].any() and np.isnan(res.tip_errors()[4:6]).all()
    np.testing.assert_allclose(res.qpos[4], res.qpos[3], atol=1e-2)


def test_root_joint_values_unwrap_and_invert_the_floating_chain():
    spec = robot_hand("inspire_right")
    tree = spec.tree
    T = 40
    q = np.zeros((T, len(tree.driven)))
    root = [tree.driven.index(n) for n in spec.root_joints]
    q[:, root[5]] = np.linspace(0, 3 * np.pi, T)  # more than one turn about z
    q[:, root[3]] = 0.3
    _, root_to_base = hand_offset(spec)
    base = tree.forward(q, [spec.base_link])[:, 0]
    values = root_joint_values(base @ inverse(root_to_base))
    assert np.abs(np.diff(values[:, 3:], axis=0)).max() < 0.5  # no 2 pi jumps
    q2 = q.copy()
    q2[:, root] = values
    np.testing.assert_allclose(tree.forward(q2, [spec.base_link])[:, 0], base, atol=1e-9)


def test_bad_settings_and_no_hand_fail_clearly():
    with pytest.raises(ValueError, match="smoothing_window"):
        RetargetConfig(smoothing_window=4)
    with pytest.raises(ValueError, match="robot.hand"):
        robot_hand("allegro")
    spec = robot_hand("inspire_right")
    with pytest.raises(ValueError, match="no frame has a valid hand"):
        retarget(np.full((3, 21, 3), np.nan), np.zeros(3, bool), spec, RetargetConfig())


def test_deterministic():
    spec = robot_hand("inspire_right")
    q, _ = _random_q(spec, 8, np.random.default_rng(3))
    joints = _robot_as_human(spec, q) + np.random.default_rng(4).normal(0, 0.005, (8, 21, 3))
    a = retarget(joints, np.ones(8, bool), spec, RetargetConfig())
    b = retarget(joints, np.ones(8, bool), spec, replace(RetargetConfig()))
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.robot_keypoints, b.robot_keypoints)


def test_the_wrist_moves_off_the_palm_anchor_when_the_fingers_cannot_reach():
    # The human's fingers 12 mm off where the robot's palm frame puts them (another hand's proportions): the
    # fingers alone cannot follow a rigid shift, the wrist can.
    spec = robot_hand("inspire_right")
    q, _ = _random_q(spec, 10, np.random.default_rng(5))
    joints = _robot_as_human(spec, q)
    moved = [j for j in range(21) if j not in PALM_HUMAN]
    joints[:, moved] += np.array([0.004, -0.008, 0.008])
    held = retarget(joints, np.ones(10, bool), spec,
                    replace(EXACT, wrist_position_weight=1e6, wrist_rotation_weight=1e6))
    free = retarget(joints, np.ones(10, bool), spec, EXACT)
    assert np.nanmedian(held.tip_errors()) > 0.006
    assert np.nanmedian(free.tip_errors()) < 0.5 * np.nanmedian(held.tip_errors())
    # the base link still follows the root joints through the URDF's chain
    np.testing.assert_allclose(free.root_frame @ spec.tree.forward(free.qpos, [spec.base_link])[:, 0],
                               free.base_poses, atol=1e-9)


def test_fingers_in_contact_aim_at_their_grasp_targets():
    spec = robot_hand("inspire_right")
    q, _ = _random_q(spec, 8, np.random.default_rng(6))
    joints = _robot_as_human(spec, q)
    palm = palm_frames(joints[:, 0], joints[:, [5, 9, 13, 17]])
    tips = joints[:, list(FINGERTIP_HUMAN)]
    pressed = tips - 0.006 * palm[:, None, :3, 2]  # 6 mm along the palm normal, thumb and index only
    contact = np.zeros((8, 5), bool)
    contact[:, :2] = True
    res = retarget(joints, np.ones(8, bool), spec, EXACT, GraspTargets(tips=pressed, contact=contact))
    base = retarget(joints, np.ones(8, bool), spec, EXACT)
    to_target = np.linalg.norm(res.robot_tips - pressed, axis=-1)[:, :2]
    before = np.linalg.norm(base.robot_tips - pressed, axis=-1)[:, :2]
    assert np.median(to_target) < 0.5 * np.median(before)
    # errors are still reported against the human hand
    np.testing.assert_allclose(res.tip_errors(), np.linalg.norm(res.robot_tips - tips, axis=-1))


def test_grasp_clearance_keeps_the_palm_out_of_the_object():
    # A ball where the robot's palm sits: with the clearance term the hand's hulls end up outside it.
    import trimesh

    from egoaero.contact.gaps import batched_signed_distances
    from egoaero.geometry.surface import SurfaceSamples
    from egoaero.robot.grasp import link_surface_points

    spec = robot_hand("inspire_right")
    q, _ = _random_q(spec, 6, np.random.default_rng(7))
    joints = _robot_as_human(spec, q)
    palm = palm_frames(joints[:, 0], joints[:, [5, 9, 13, 17]])
    surface = SurfaceSamples.from_mesh(trimesh.creation.icosphere(3, 0.03), 3000, np.random.default_rng(0))
    poses = np.tile(np.eye(4), (6, 1, 1))
    poses[:, :3, 3] = palm[:, :3, 3] - 0.035 * palm[:, :3, 2]  # 5 mm into the palm side
    grasp = GraspTargets(tips=joints[:, list(FINGERTIP_HUMAN)], contact=np.zeros((6, 5), bool), object_poses=poses,
                         object_valid=np.ones(6, bool), surface=surface)
    links, pts, row = link_surface_points(spec.urdf, 48)

    def deepest(res):
        fk = (res.root_frame @ spec.tree.forward(res.qpos, list(links)))[:, row]  # (T,P,4,4) table frame
        x = np.einsum("tpij,pj->tpi", fk[..., :3, :3], pts) + fk[..., :3, 3]
        return np.nanmin(np.where(np.isfinite(s := batched_signed_distances(x, poses, surface, 0.02)[0]), s, np.nan))

    free = retarget(joints, np.ones(6, bool), spec, EXACT)
    cleared = retarget(joints, np.ones(6, bool), spec, replace(EXACT, clearance_weight=10.0), grasp)
    assert deepest(free) < -0.004
    assert deepest(cleared) > -0.002
