import json

import numpy as np
import pytest

from egoaero.demo.assemble import AssembleConfig, Demo, assemble
from egoaero.demo.smoothing import smooth_poses, smooth_translations
from egoaero.geometry import se3, so3
from egoaero.geometry.plane import Plane
from egoaero.io import SequenceError
from egoaero.io.demo import read_demo, write_demo

T = 12


def _scene(rng):
    """A camera wandering above a table z = 0 (world = table here, but poses are given relative to the first
    camera as ego_motion writes them); an object lifted and turned; a hand beside it."""
    cam_in_table = np.tile(np.eye(4), (T, 1, 1))
    for t in range(T):
        eye = np.array([0.5 + 0.01 * t, 0.0, 0.45])
        z = -eye / np.linalg.norm(eye)  # look at the origin
        x = np.cross(z, [0, 0, 1.0])
        x /= np.linalg.norm(x)
        cam_in_table[t, :3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        cam_in_table[t, :3, 3] = eye
    obj_in_table = np.tile(np.eye(4), (T, 1, 1))
    obj_in_table[:, :3, 3] = np.stack([np.zeros(T), np.zeros(T), 0.03 + 0.01 * np.arange(T)], axis=1)
    obj_in_table[:, :3, :3] = so3.exp(np.stack([np.zeros(T), np.zeros(T), 0.1 * np.arange(T)], axis=1))
    world_from_table = se3.inverse(cam_in_table[0])  # world = the first camera
    camera = world_from_table @ cam_in_table
    obj_to_cam = se3.inverse(cam_in_table) @ obj_in_table
    table = Plane(np.array([0, 0, 1.0]), 0.0).transformed(world_from_table)
    hand_table = rng.normal(0, 0.02, (T, 21, 3)) + [0.05, 0.05, 0.1]
    hand_cam = np.stack([se3.transform_points(se3.inverse(cam_in_table[t]), hand_table[t]) for t in range(T)])
    return camera, obj_to_cam, table, obj_in_table, cam_in_table, hand_cam, hand_table


def test_assemble_puts_everything_in_the_table_frame():
    rng = np.random.default_rng(0)
    camera, obj_to_cam, table, obj_true, cam_true, hand_cam, hand_true = _scene(rng)
    valid = np.ones(T, bool)
    off = AssembleConfig(object_smoothing_frames=1, hand_smoothing_frames=1)
    W, verts, joints, obj, cam = assemble(hand_cam, hand_cam, valid, camera, obj_to_cam, valid, table, off)
    # Origin under the object's first position (0, 0, 0.03 above the table), x toward the person (+x here).
    np.testing.assert_allclose(obj, obj_true, atol=1e-9)
    np.testing.assert_allclose(cam, cam_true, atol=1e-9)
    np.testing.assert_allclose(joints, hand_true, atol=1e-9)
    np.testing.assert_allclose(verts, hand_true, atol=1e-6)


def test_smoothing_is_light_and_keeps_the_object_off_the_table():
    rng = np.random.default_rng(1)
    camera, obj_to_cam, table, obj_true, _, hand_cam, _ = _scene(rng)
    valid = np.ones(T, bool)
    jitter = se3.exp(np.concatenate([rng.normal(0, 0.002, (T, 3)), rng.normal(0, 0.01, (T, 3))], axis=1))
    _, _, _, obj, _ = assemble(hand_cam, hand_cam, valid, camera, obj_to_cam @ jitter, valid, table,
                               AssembleConfig(object_smoothing_frames=5, hand_smoothing_frames=5))
    heights = obj[:, 2, 3]
    assert heights.min() > 0.02 and heights[-3:].mean() > 0.1  # still lifted: nothing pulls it to the table
    turn = so3.angle(obj[-1, :3, :3] @ obj[0, :3, :3].T)
    assert 0.9 < turn < 1.2  # the 1.1 rad turn survives


def test_smooth_translations_uses_valid_frames_only_and_leaves_invalid_ones():
    x = np.arange(7.0)[:, None] * [1.0, 0, 0]
    x[3] = [100.0, 0, 0]
    valid = np.ones(7, bool)
    valid[3] = False
    out = smooth_translations(x, valid, 3)
    assert out[3, 0] == 100.0  # untouched
    assert out[2, 0] == pytest.approx(1.5)  # mean of frames 1 and 2 (3 is invalid)
    np.testing.assert_allclose(smooth_poses(np.tile(np.eye(4), (5, 1, 1)), np.ones(5, bool), 3),
                               np.tile(np.eye(4), (5, 1, 1)))


def test_even_windows_are_refused():
    with pytest.raises(ValueError, match="assemble.hand_smoothing_frames"):
        AssembleConfig(object_smoothing_frames=5, hand_smoothing_frames=4)


def _demo() -> Demo:
    z = np.zeros
    return Demo(hand_vertices=z((T, 5, 3), np.float32), hand_joints=z((T, 21, 3)), hand_valid=np.ones(T, bool),
                hand_interpolated=z(T, bool), hand_faces=z((2, 3), int), hand_label=z(5, int),
                hand_finger=z(5, int), hand_chain_weight=z(5), object_poses=np.tile(np.eye(4), (T, 1, 1)),
                object_valid=np.ones(T, bool), camera_poses=np.tile(np.eye(4), (T, 1, 1)), table_from_world=np.eye(4),
                header={"format": "egoaero-demo/1", "frames": T, "fps": 30.0, "units": "metres"})


def test_demo_round_trip_and_clear_errors(tmp_path):
    npz, header = tmp_path / "demo.npz", tmp_path / "demo.json"
    write_demo(npz, header, _demo())
    back = read_demo(npz)
    assert back.header["frames"] == T and back.hand_vertices.dtype == np.float32
    np.testing.assert_array_equal(back.object_poses, _demo().object_poses)
    header.write_text(json.dumps({"format": "egoaero-demo/1", "frames": T + 1}))
    with pytest.raises(SequenceError, match="hand_vertices has 12 frames; the header says 13"):
        read_demo(npz)
    header.write_text(json.dumps({"format": "other/9", "frames": T}))
    with pytest.raises(SequenceError, match="format"):
        read_demo(npz)
