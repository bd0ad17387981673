from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh
from io_sequence_factory import K, STEMS, H, T, Truth, W

from egoaero.io import (
    HandEstimates,
    RunLayout,
    Sequence,
    SequenceMeta,
    SequenceWriter,
    depth_to_units,
    validate_sequence,
)


def test_round_trip_is_exact(sequence: Truth) -> None:
    seq = Sequence.open(sequence.path)

    assert seq.meta == sequence.meta
    np.testing.assert_array_equal(seq.K, K)
    assert seq.stems == tuple(STEMS)
    assert seq.num_frames == len(seq) == T
    assert seq.image_size == (W, H)
    scale = sequence.meta.depth_scale
    for i in range(T):
        np.testing.assert_array_equal(seq.rgb(i), sequence.rgb[i])
        depth = seq.depth(i)
        assert depth.dtype == np.float32 and depth.shape == (H, W)
        written = sequence.depth[i]
        kept = np.isfinite(written) & (written > 0) & (written / scale <= 65535)
        assert np.abs(depth[kept] - written[kept]).max() <= scale / 2 + 1e-7
        assert (depth[~kept] == 0).all()
        np.testing.assert_array_equal(seq.object_mask(i), sequence.object_masks[i])
        np.testing.assert_array_equal(seq.hand_mask(i), sequence.hand_masks[i])
    assert not seq.object_mask(2).any()  # the missed frame
    assert seq.depth(0)[10, 10] == 0 and seq.depth(1)[11, 11] == 0  # NaN and beyond-uint16 are invalid

    hand = seq.hand_estimates()
    assert hand is not None
    for name, array in sequence.hand.arrays().items():
        np.testing.assert_array_equal(getattr(hand, name), array)

    gt = seq.gt
    assert gt is not None
    np.testing.assert_array_equal(gt.camera_poses, sequence.gt["camera_poses"])
    np.testing.assert_array_equal(gt.object_poses, sequence.gt["object_poses"])
    np.testing.assert_array_equal(gt.hand_joints, sequence.gt["hand_joints"])
    np.testing.assert_array_equal(gt.hand_vertices, sequence.gt["hand_vertices"])
    np.testing.assert_array_equal(gt.contacts, sequence.gt["contacts"])
    np.testing.assert_array_equal(gt.load("table_plane"), sequence.gt["table_plane"])
    assert gt.names == sorted(sequence.gt)
    mesh = trimesh.load(gt.object_mesh, force="mesh")
    np.testing.assert_allclose(mesh.bounds, sequence.mesh.bounds)

    assert validate_sequence(sequence.path).num_frames == T


def test_negative_and_out_of_range_frames(sequence: Truth) -> None:
    seq = Sequence.open(sequence.path)
    np.testing.assert_array_equal(seq.rgb(-1), sequence.rgb[-1])
    with pytest.raises(IndexError):
        seq.depth(T)


def test_gt_arrays_are_cached_read_only(sequence: Truth) -> None:
    gt = Sequence.open(sequence.path).gt
    assert gt is not None and gt.camera_poses is gt.camera_poses
    with pytest.raises(ValueError):
        gt.camera_poses[0, 0, 0] = 2.0


def test_optional_parts_absent(tmp_path: Path) -> None:
    with SequenceWriter(tmp_path / "seq") as writer:
        writer.write_K(K)
        writer.write_frame("a", np.zeros((H, W, 3), np.uint8), np.ones((H, W)))
    seq = Sequence.open(tmp_path / "seq")
    assert seq.meta == SequenceMeta()
    assert seq.object_mask(0) is None and seq.hand_mask(0) is None and not seq.has_masks("object")
    assert seq.hand_estimates() is None
    assert seq.gt is None
    validate_sequence(tmp_path / "seq")


def test_bundlesdf_folder_without_meta_reads(tmp_path: Path) -> None:
    root = tmp_path / "bundlesdf"
    for folder in ("rgb", "depth", "masks"):
        (root / folder).mkdir(parents=True)
    np.savetxt(root / "cam_K.txt", K)
    rng = np.random.default_rng(1)
    mask = np.zeros((H, W), np.uint8)
    mask[10:20, 5:30] = 255
    for stem in ("0000001", "0000002", "0000003"):
        cv2.imwrite(str(root / "rgb" / f"{stem}.png"), rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
        cv2.imwrite(str(root / "depth" / f"{stem}.png"), np.full((H, W), 750, np.uint16))
        if stem != "0000003":
            cv2.imwrite(str(root / "masks" / f"{stem}.png"), mask)

    seq = validate_sequence(root)
    assert seq.meta == SequenceMeta()
    np.testing.assert_allclose(seq.K, K)
    np.testing.assert_allclose(seq.depth(0), 0.75)
    np.testing.assert_array_equal(seq.object_mask(1), mask > 0)
    assert not seq.object_mask(2).any()  # no file: a missed frame
    assert seq.hand_mask(0) is None


def test_jpeg_colour_and_colour_masks_read(tmp_path: Path) -> None:
    root = tmp_path / "seq"
    for folder in ("rgb", "depth", "masks/object"):
        (root / folder).mkdir(parents=True)
    np.savetxt(root / "cam_K.txt", K)
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 2] = 250  # BGR on disk: red
    cv2.imwrite(str(root / "rgb" / "000000.jpg"), rgb, [cv2.IMWRITE_JPEG_QUALITY, 100])
    cv2.imwrite(str(root / "depth" / "000000.png"), np.ones((H, W), np.uint16))
    colour_mask = np.zeros((H, W, 3), np.uint8)
    colour_mask[5:9, 5:9, 1] = 128  # only the green channel
    cv2.imwrite(str(root / "masks" / "object" / "000000.png"), colour_mask)

    seq = validate_sequence(root)
    assert abs(int(seq.rgb(0)[0, 0, 0]) - 250) <= 2 and seq.rgb(0)[0, 0, 2] <= 2
    assert seq.object_mask(0).sum() == 16


def test_writer_exception_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError), SequenceWriter(tmp_path / "seq") as writer:
        writer.write_K(K)
        writer.write_frame("000000", np.zeros((H, W, 3), np.uint8), np.ones((H, W)))
        raise RuntimeError("synth killed")
    assert list(tmp_path.iterdir()) == []


def test_writer_refuses_an_incomplete_sequence_and_leaves_nothing(tmp_path: Path) -> None:
    writer = SequenceWriter(tmp_path / "seq")
    writer.write_frame("000000", np.zeros((H, W, 3), np.uint8), np.ones((H, W)))
    with pytest.raises(ValueError, match="no intrinsics"):
        writer.commit()
    assert list(tmp_path.iterdir()) == []

    writer = SequenceWriter(tmp_path / "seq")
    writer.write_K(K)
    writer.write_frame("000000", np.zeros((H, W, 3), np.uint8), np.ones((H, W)))
    writer.write_gt("camera_poses", np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ValueError, match="camera_poses.npy has 2 frames, the sequence 1"):
        writer.commit()
    assert list(tmp_path.iterdir()) == []


def test_writer_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "seq"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with pytest.raises(FileExistsError):
        SequenceWriter(target)
    writer = SequenceWriter(target, overwrite=True)
    writer.write_K(K)
    writer.write_frame("000000", np.zeros((H, W, 3), np.uint8), np.ones((H, W)))
    assert (target / "old.txt").exists()  # nothing changes before commit
    writer.commit()
    assert not (target / "old.txt").exists()
    assert Sequence.open(target).num_frames == 1


def test_writer_abort(tmp_path: Path) -> None:
    writer = SequenceWriter(tmp_path / "seq")
    writer.write_frame("000000", np.zeros((H, W, 3), np.uint8), np.ones((H, W)))
    writer.abort()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError):
        writer.write_K(K)


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    writer = SequenceWriter(tmp_path / "seq")
    rgb, depth = np.zeros((H, W, 3), np.uint8), np.ones((H, W))
    writer.write_frame("000010", rgb, depth)
    with pytest.raises(ValueError, match="does not sort after"):
        writer.write_frame("000009", rgb, depth)
    with pytest.raises(ValueError, match="stem"):
        writer.write_frame("../x", rgb, depth)
    with pytest.raises(ValueError, match="float metres"):
        writer.write_frame("000011", rgb, np.ones((H, W), np.uint16))
    with pytest.raises(ValueError, match="uint8"):
        writer.write_frame("000011", rgb.astype(np.float32), depth)
    with pytest.raises(ValueError, match="differs from the first frame"):
        writer.write_frame("000011", rgb[:10], depth[:10])
    with pytest.raises(ValueError, match="write the frame before"):
        writer.write_mask("object", "000011", np.zeros((H, W), bool))
    with pytest.raises(ValueError, match="depth_scale cannot change"):
        writer.write_meta(SequenceMeta(depth_scale=0.0001))
    with pytest.raises(ValueError, match="not a rigid"):
        writer.write_gt("object_poses", np.tile(2 * np.eye(4), (1, 1, 1)))
    with pytest.raises(ValueError, match="focal"):
        writer.write_K(np.diag([0.0, 1.0, 1.0]))
    writer.abort()


def test_depth_to_units() -> None:
    depth = np.array([0.0, 0.00049, 0.0005, 0.0015, 65.535, 65.536, -1.0, np.nan, np.inf])
    np.testing.assert_array_equal(depth_to_units(depth, 0.001), [0, 0, 0, 2, 65535, 0, 0, 0, 0])


def test_hand_estimates_accept_zero_one_valid_and_reject_bad_shapes() -> None:
    joints = np.zeros((3, 21, 3))
    assert HandEstimates(joints, np.array([1.0, 0.0, 1.0])).valid.dtype == np.bool_
    with pytest.raises(ValueError, match=r"mano_betas has shape \(3, 9\); expected \(3, 10\)"):
        HandEstimates(joints, np.ones(3, bool), mano_betas=np.zeros((3, 9)))


def test_meta_rejects_unknown_keys_with_a_suggestion() -> None:
    with pytest.raises(ValueError, match=r"unknown key 'fsp' \(did you mean 'fps'\?\)"):
        SequenceMeta.from_mapping({"fsp": 30})
    assert SequenceMeta.from_mapping({"fps": 60}).fps == 60.0


def test_run_layout(tmp_path: Path) -> None:
    layout = RunLayout(tmp_path / "run")
    assert layout.stage_dir("hand") == tmp_path / "run" / "hand"
    assert layout.stage_record_path("hand") == tmp_path / "run" / "hand" / "stage.json"
    assert layout.recorded_stages() == []
    for stage in ("segment", "hand"):
        layout.stage_record_path(stage).parent.mkdir(parents=True)
        layout.stage_record_path(stage).write_text("{}")
    (tmp_path / "run" / "notes").mkdir()
    assert layout.recorded_stages() == ["hand", "segment"]
    with pytest.raises(ValueError):
        layout.stage_dir("../x")
