import dataclasses

import numpy as np
import pytest

from egoaero.geometry import se3
from egoaero.metrics import camera_metrics
from egoaero.slam.config import SlamConfig, StaticSceneConfig, TableConfig
from egoaero.slam.ego_motion import EgoMotion, PoseSource, bridge_gaps
from egoaero.slam.static_scene import lift, static_mask
from egoaero.slam.table import fit_table, table_frame

from _plane_scene import DEPTH, K, render, texture, trajectory

CFG = SlamConfig(scene=StaticSceneConfig(min_range=0.3, max_range=4.0, stride=4, mask_dilate_px=2, min_points=200))


def _track(cfg, poses, blank=()):
    tex = texture()
    ego = EgoMotion(cfg, K)
    out = []
    for i, pose in enumerate(poses):
        rgb, depth = render(pose, tex)
        if i in blank:  # the view is blocked: nothing in range
            rgb, depth = np.zeros_like(rgb), np.zeros_like(depth)
        out.append(ego.track(rgb, depth))
    return out


def test_static_mask_drops_dilated_moving_parts_and_out_of_range_depth():
    depth = np.full((40, 40), 1.0, np.float32)
    depth[0, 0] = 0.1  # too near
    depth[0, 1] = 5.0  # too far
    hand = np.zeros((40, 40), bool)
    hand[20, 20] = True
    keep = static_mask(depth, dataclasses.replace(CFG.scene, mask_dilate_px=3), hand, None)
    assert not keep[0, 0] and not keep[0, 1]
    assert not keep[20, 23] and keep[20, 24]
    rows, cols = np.nonzero(~keep[5:, :])
    r = np.hypot(rows + 5 - 20, cols - 20)
    assert r.max() <= 3 * np.sqrt(2)  # grown by 3 px, no further
    yy, xx = np.mgrid[:40, :40]
    assert not keep[np.hypot(yy - 20, xx - 20) <= 3].any()  # the whole radius-3 disc is dropped


def test_lift_gives_points_and_camera_facing_normals_on_a_plane():
    _, depth = render(np.eye(4), texture())
    keep = depth > 0
    uv = np.array([[100.3, 80.7], [2.0, 2.0], [200.0, 150.0]])
    ok, points, normals = lift(depth, K, keep, uv, step=3)
    assert ok.tolist() == [True, False, True]  # the second is too close to the border for its neighbours
    np.testing.assert_allclose(points[:, 2], DEPTH, atol=1e-6)
    np.testing.assert_allclose(normals, [[0, 0, -1]] * 2, atol=1e-6)


def test_visual_odometry_follows_the_camera_over_a_plane_where_icp_alone_slides():
    poses = trajectory(30)
    placed = _track(CFG, poses)
    est = np.stack([p.pose for p in placed])
    assert [p.source for p in placed[1:]] == [PoseSource.VISUAL] * 29
    assert camera_metrics(est, poses)["ate_rmse_mm"] < 2.0
    # The KISS-ICP baseline sees one plane: three of its six degrees of freedom are unobserved.
    kiss = np.stack([p.pose for p in _track(dataclasses.replace(CFG, method="kiss_icp"), poses)])
    assert camera_metrics(kiss, poses)["ate_rmse_mm"] > 2 * camera_metrics(est, poses)["ate_rmse_mm"]


def test_a_blocked_view_is_lost_then_relocalised_and_bridged():
    poses = trajectory(24)
    placed = _track(CFG, poses, blank=range(10, 15))
    source = np.array([p.source for p in placed])
    assert (source[10:15] == PoseSource.LOST).all()
    assert (source[15:] == PoseSource.VISUAL).all()  # re-localised against the keyframe kept through the gap
    bridged = bridge_gaps(np.stack([p.pose for p in placed]), source, max_icp_run=15)
    assert camera_metrics(bridged, poses)["ate_rmse_mm"] < 3.0


def test_bridge_gaps_interpolates_short_icp_stretches_but_keeps_long_ones():
    poses = np.tile(np.eye(4), (10, 1, 1))
    poses[:, 0, 3] = np.arange(10) * 0.01
    noisy = poses.copy()
    noisy[3:5, 1, 3] = 0.05  # two ICP frames that slid sideways
    source = np.full(10, PoseSource.VISUAL)
    source[0] = PoseSource.FIRST
    source[3:5] = PoseSource.ICP
    np.testing.assert_allclose(bridge_gaps(noisy, source, max_icp_run=2), poses, atol=1e-9)
    np.testing.assert_allclose(bridge_gaps(noisy, source, max_icp_run=1), noisy)


def test_ego_motion_is_deterministic():
    poses = trajectory(8)
    a = np.stack([p.pose for p in _track(CFG, poses)])
    b = np.stack([p.pose for p in _track(CFG, poses)])
    np.testing.assert_array_equal(a, b)


def test_kiss_icp_registers_on_one_thread_so_the_poses_repeat_bit_for_bit():
    """TBB's parallel reduction sums in a scheduling-dependent order: with several threads, demo_box's camera poses
    differed in the last bits from run to run, enough to flip a contact frame downstream."""
    from egoaero.slam.kiss import kiss_config

    cfg = dataclasses.replace(CFG, method="kiss_icp")
    assert kiss_config(cfg.kiss, cfg.scene).registration.max_num_threads == 1
    poses = trajectory(8)
    a = np.stack([p.pose for p in _track(cfg, poses)])
    b = np.stack([p.pose for p in _track(cfg, poses)])
    np.testing.assert_array_equal(a, b)


def test_table_frame_has_z_up_origin_under_the_object_and_x_toward_the_person():
    rng = np.random.default_rng(0)
    tilt = se3.make_pose(se3.exp(np.array([0, 0, 0, 0.3, -0.2, 0.1]))[:3, :3], np.array([0.1, -0.2, 0.5]))
    table_pts = rng.uniform(-0.5, 0.5, (3000, 3)) * [1, 1, 0] + rng.normal(0, 0.001, (3000, 3)) * [0, 0, 1]
    wall = rng.uniform(-1, 1, (6000, 3)) * [1, 0, 1] + [0, 1.5, 0]  # a bigger plane farther away
    world = se3.transform_points(tilt, np.concatenate([table_pts, wall]))
    camera = se3.transform_points(tilt, np.array([[0.6, 0.0, 0.5]]))[0]
    obj = se3.transform_points(tilt, np.array([[0.1, 0.05, 0.04]]))[0]
    cfg = TableConfig(frames=1, near_object=0.4, inlier_mm=5.0, trials=300, max_points=20000)
    plane = fit_table(world, cfg, camera, near=obj)
    T = table_frame(plane, obj, camera)
    in_table = se3.transform_points(T, np.stack([obj, camera]))
    np.testing.assert_allclose(in_table[0], [0, 0, 0.04], atol=3e-3)  # origin under the object, object above
    assert in_table[1, 2] == pytest.approx(0.5, abs=3e-3)  # camera 0.5 m above the table
    assert in_table[1, 0] > 0.4 and abs(in_table[1, 1]) < 3e-3  # x points toward the person
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_an_icp_placed_keyframe_gives_way_to_the_trusted_pool():
    from egoaero.slam.visual import VisualOdometry

    tex = texture()
    poses = trajectory(6)
    vo = VisualOdometry(CFG.visual)
    rgb, depth = render(poses[0], tex)
    vo.set_keyframe(vo.features(rgb, depth, K, depth > 0), poses[0])
    wrong = poses[3].copy()
    wrong[:3, 3] += [0.05, 0.0, 0.0]  # where ICP slid to while the view was blocked
    rgb3, depth3 = render(poses[3], tex)
    vo.set_keyframe(vo.features(rgb3, depth3, K, depth3 > 0), wrong, trusted=False)
    rgb5, depth5 = render(poses[5], tex)
    est = vo.estimate(vo.features(rgb5, depth5, K, depth5 > 0), lambda pose: True)
    assert vo.trusted and est.pose is not None
    assert np.linalg.norm(est.pose[:3, 3] - poses[5][:3, 3]) < 0.003  # placed by the trusted keyframe
    # A pose the gate refuses is no pose.
    assert vo.estimate(vo.features(rgb5, depth5, K, depth5 > 0), lambda pose: False).pose is None
