"""Every validation failure names the offending file in one line (what `egoaero validate` prints before exit 2)."""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from io_sequence_factory import H, T, Truth, W

from egoaero.io import SequenceError, validate_sequence


def write_png(path: Path, image: np.ndarray) -> None:
    assert cv2.imwrite(str(path), image)


def save_hand(root: Path, **arrays: np.ndarray) -> None:
    np.savez(root / "hand" / "estimates.npz", **arrays)


def hand_arrays(root: Path) -> dict[str, np.ndarray]:
    with np.load(root / "hand" / "estimates.npz") as npz:
        return {name: npz[name] for name in npz.files}


def with_hand(**changes: np.ndarray | None) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        arrays = hand_arrays(root)
        for name, value in changes.items():
            if value is None:
                del arrays[name]
            else:
                arrays[name] = value
        save_hand(root, **arrays)

    return mutate


def nan_in_valid_frame(root: Path) -> None:
    arrays = hand_arrays(root)
    arrays["joints"][3, 4, 1] = np.nan
    save_hand(root, **arrays)


def save_as(path: Path, save: Callable[..., None], array: np.ndarray) -> None:
    # Through a file object, so np.save / np.savez cannot append their own suffix to the name.
    with open(path, "wb") as handle:
        save(handle, array)


def truncate(relative: str, keep: float = 0.6) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        data = path.read_bytes()
        path.write_bytes(data[: int(len(data) * keep)])

    return mutate


def corrupt_middle(relative: str) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        data = bytearray(path.read_bytes())
        data[60:-20] = bytes(len(data) - 80)  # IEND still at the end: only a full decode can tell
        path.write_bytes(bytes(data))

    return mutate


def write_text(relative: str, text: str | bytes) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)

    return mutate


def remove(relative: str) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        shutil.rmtree(path) if path.is_dir() else path.unlink()

    return mutate


def image(relative: str, array: np.ndarray) -> Callable[[Path], None]:
    return lambda root: write_png(root / relative, array)


def gt_array(name: str, array: np.ndarray) -> Callable[[Path], None]:
    return lambda root: np.save(root / "gt" / f"{name}.npy", array)


def empty_rgb(root: Path) -> None:
    for path in (root / "rgb").iterdir():
        path.unlink()


def jpeg_truncated(root: Path) -> None:
    png = root / "rgb" / "000001.png"
    ok, data = cv2.imencode(".jpg", cv2.imread(str(png)))
    png.unlink()
    (root / "rgb" / "000001.jpg").write_bytes(data.tobytes()[:-300])


def scaled_pose(root: Path) -> None:
    poses = np.load(root / "gt" / "object_poses.npy")
    poses[2, :3, :3] *= 1.1
    np.save(root / "gt" / "object_poses.npy", poses)


def nan_pose(root: Path) -> None:
    poses = np.load(root / "gt" / "camera_poses.npy")
    poses[4, 0, 3] = np.inf
    np.save(root / "gt" / "camera_poses.npy", poses)


def unpadded_stems(root: Path) -> None:
    for stem in ("9", "10"):
        shutil.copy(root / "rgb" / "000000.png", root / "rgb" / f"{stem}.png")
        shutil.copy(root / "depth" / "000000.png", root / "depth" / f"{stem}.png")


def stray_bundlesdf_mask(root: Path) -> None:
    write_png(root / "masks" / "000000.png", np.zeros((H, W), np.uint8))


gradient = np.tile(np.linspace(0, 255, W).astype(np.uint8), (H, 1))
V = np.zeros((T, 21, 3))


def case(name: str, mutate: Callable[[Path], None], relative: str, problem: str) -> object:
    """A broken sequence: the mutation, the file its error must name, and a regex its problem must match."""
    return pytest.param(mutate, relative, problem, id=name)


CASES = [
    # meta.yaml
    case("meta_bad_yaml", write_text("meta.yaml", "fps: [30\n"), "meta.yaml", r"not valid YAML at line \d"),
    case("meta_not_bytes", write_text("meta.yaml", b"\xff\xfe\x00bad"), "meta.yaml", "unreadable"),
    case("meta_not_mapping", write_text("meta.yaml", "- 1\n- 2\n"), "meta.yaml", "must be a mapping"),
    case("meta_unknown_key", write_text("meta.yaml", "fsp: 30\n"),
         "meta.yaml", r"unknown key 'fsp' \(did you mean 'fps'\?\)"),
    case("meta_format", write_text("meta.yaml", "format: egoaero-seq/2\n"),
         "meta.yaml", "format 'egoaero-seq/2' is not supported"),
    case("meta_fps_zero", write_text("meta.yaml", "fps: 0\n"), "meta.yaml", r"fps must be > 0"),
    case("meta_fps_text", write_text("meta.yaml", "fps: fast\n"), "meta.yaml", "fps must be a number"),
    case("meta_depth_scale", write_text("meta.yaml", "depth_scale: -0.001\n"), "meta.yaml", r"depth_scale must be > 0"),
    case("meta_hand", write_text("meta.yaml", "hand: both\n"), "meta.yaml", "hand must be 'right' or 'left'"),
    # cam_K.txt
    case("K_missing", remove("cam_K.txt"), "cam_K.txt", "missing"),
    case("K_not_3x3", write_text("cam_K.txt", "1 0 2\n0 1 2\n"), "cam_K.txt", "expected 3 lines of 3 numbers"),
    case("K_not_numbers", write_text("cam_K.txt", "fx 0 2\n0 1 2\n0 0 1\n"), "cam_K.txt", "expected numbers"),
    case("K_focal", write_text("cam_K.txt", "0 0 32\n0 60 24\n0 0 1\n"), "cam_K.txt", "focal lengths must be > 0"),
    case("K_last_row", write_text("cam_K.txt", "60 0 32\n0 60 24\n32 24 1\n"), "cam_K.txt", "last row must be 0 0 1"),
    # listings
    case("no_frames", empty_rgb, "rgb", "no frames"),
    case("no_rgb_dir", remove("rgb"), "rgb", "missing"),
    case("depth_missing", remove("depth/000003.png"),
         "depth/000003.png", re.escape("missing (rgb/000003.png has no depth)")),
    case("depth_extra", image("depth/000099.png", np.ones((H, W), np.uint16)), "depth/000099.png", "no colour frame"),
    case("unpadded_stems", unpadded_stems, "rgb", re.escape("('10' sorts before '9'); zero-pad")),
    case("mask_stray_name", image("masks/object/0001.png", np.zeros((H, W), np.uint8)),
         "masks/object/0001.png", "no colour frame"),
    case("mask_two_conventions", stray_bundlesdf_mask, "masks/000000.png", "use one convention"),
    # images
    case("rgb_truncated", truncate("rgb/000002.png"), "rgb/000002.png", "truncated PNG"),
    case("rgb_cut_at_end", truncate("rgb/000002.png", keep=0.999), "rgb/000002.png", "truncated PNG"),
    case("rgb_corrupt", corrupt_middle("rgb/000002.png"), "rgb/000002.png", "cannot be decoded"),
    case("rgb_not_image", write_text("rgb/000004.png", "hello"), "rgb/000004.png", "cannot be decoded"),
    case("rgb_jpeg_truncated", jpeg_truncated, "rgb/000001.jpg", "truncated JPEG"),
    case("rgb_16bit", image("rgb/000001.png", np.zeros((H, W, 3), np.uint16)),
         "rgb/000001.png", "colour must be 8-bit"),
    case("depth_truncated", truncate("depth/000004.png"), "depth/000004.png", "truncated PNG"),
    case("depth_8bit", image("depth/000001.png", np.ones((H, W), np.uint8)),
         "depth/000001.png", r"16-bit, saw 8-bit \(uint8\)"),
    case("depth_colour", image("depth/000001.png", np.ones((H, W, 3), np.uint16)),
         "depth/000001.png", "single-channel"),
    case("depth_size", image("depth/000000.png", np.ones((24, 32), np.uint16)),
         "depth/000000.png", re.escape("size 32x24 (WxH) differs from the colour size 64x48 (WxH)")),
    case("rgb_size_changes", image("rgb/000003.png", np.zeros((40, W, 3), np.uint8)),
         "rgb/000003.png", re.escape("size 64x40 (WxH) differs from rgb/000000.png's size 64x48 (WxH)")),
    case("mask_size", image("masks/object/000001.png", np.zeros((H, 10), np.uint8)),
         "masks/object/000001.png", re.escape("size 10x48 (WxH) differs from the colour size 64x48 (WxH)")),
    case("mask_not_binary", image("masks/hand/000004.png", gradient),
         "masks/hand/000004.png", "not a binary mask: 64 distinct"),
    case("mask_truncated", truncate("masks/hand/000000.png"), "masks/hand/000000.png", "truncated PNG"),
    # hand/estimates.npz
    case("hand_unreadable", write_text("hand/estimates.npz", b"PK\x03\x04 not a zip"),
         "hand/estimates.npz", "unreadable as .npz"),
    case("hand_is_npy", lambda root: save_as(root / "hand" / "estimates.npz", np.save, V),
         "hand/estimates.npz", "not an .npz archive"),
    case("hand_no_joints", with_hand(joints=None), "hand/estimates.npz", "no 'joints' array"),
    case("hand_no_valid", with_hand(valid=None), "hand/estimates.npz", "no 'valid' array"),
    case("hand_joints_shape", with_hand(joints=np.zeros((T, 20, 3))),
         "hand/estimates.npz", re.escape("joints has shape (5, 20, 3); expected (5, 21, 3) (T = 5, the number")),
    case("hand_joints_frames", with_hand(joints=np.zeros((T - 1, 21, 3))),
         "hand/estimates.npz", re.escape("joints has shape (4, 21, 3); expected (5, 21, 3)")),
    case("hand_nan_valid", nan_in_valid_frame,
         "hand/estimates.npz", r"joints has NaN/inf in 1 frame\(s\) marked valid \(first: frame 3\)"),
    case("hand_valid_not_bool", with_hand(valid=np.array([0, 1, 2, 1, 1])), "hand/estimates.npz", "valid must be bool"),
    case("hand_valid_text", with_hand(valid=np.array(list("yynyy"))), "hand/estimates.npz", "valid must be bool"),
    case("hand_valid_shape", with_hand(valid=np.ones((T, 1), bool)),
         "hand/estimates.npz", re.escape("valid has shape (5, 1); expected (5,)")),
    case("hand_vertices_shape", with_hand(vertices=np.zeros((T, 778))),
         "hand/estimates.npz", re.escape("vertices has shape (5, 778); expected (5, V, 3)")),
    case("hand_pose_shape", with_hand(mano_pose=np.zeros((T, 45))),
         "hand/estimates.npz", re.escape("expected (5, 48)")),
    case("hand_betas_shape", with_hand(mano_betas=np.zeros(10)), "hand/estimates.npz", re.escape("expected (5, 10)")),
    case("hand_transl_shape", with_hand(mano_transl=np.zeros((T, 2))),
         "hand/estimates.npz", re.escape("expected (5, 3)")),
    case("hand_unknown", with_hand(vertice=V),
         "hand/estimates.npz", r"unknown array 'vertice' \(did you mean 'vertices'\?\)"),
    # gt/
    case("gt_camera_shape", gt_array("camera_poses", np.zeros((T, 3, 4))),
         "gt/camera_poses.npy", re.escape("has shape (5, 3, 4); expected (5, 4, 4)")),
    case("gt_camera_frames", gt_array("camera_poses", np.tile(np.eye(4), (T + 1, 1, 1))),
         "gt/camera_poses.npy", re.escape("expected (5, 4, 4)")),
    case("gt_camera_inf", nan_pose, "gt/camera_poses.npy", r"NaN/inf in 1 frame\(s\) \(first: frame 4\)"),
    case("gt_object_not_rigid", scaled_pose, "gt/object_poses.npy", r"object_poses\[2\] is not a rigid 4x4 transform"),
    case("gt_hand_joints", gt_array("hand_joints", np.zeros((T, 16, 3))),
         "gt/hand_joints.npy", re.escape("expected (5, 21, 3)")),
    case("gt_hand_vertices", gt_array("hand_vertices", np.zeros((T, 778))),
         "gt/hand_vertices.npy", re.escape("expected (5, V, 3)")),
    case("gt_contacts_shape", gt_array("contacts", np.zeros((T, 4), bool)),
         "gt/contacts.npy", re.escape("expected (5, 5)")),
    case("gt_contacts_values", gt_array("contacts", np.full((T, 5), 3)), "gt/contacts.npy", "contacts must be bool"),
    case("gt_unreadable", write_text("gt/table_plane.npy", b"\x93NUMPY garbage"),
         "gt/table_plane.npy", "unreadable as .npy"),
    case("gt_is_npz", lambda root: save_as(root / "gt" / "table_plane.npy", np.savez, V),
         "gt/table_plane.npy", "not a .npy array"),
    case("gt_mesh", write_text("gt/object_mesh.obj", "v 0 0 0\nv 1 0 0\n"),
         "gt/object_mesh.obj", "(no faces|unreadable mesh)"),
]


@pytest.mark.parametrize(("mutate", "relative", "problem"), CASES)
def test_validation_names_the_file(
    sequence: Truth, mutate: Callable[[Path], None], relative: str, problem: str
) -> None:
    mutate(sequence.path)
    with pytest.raises(SequenceError) as caught:
        validate_sequence(sequence.path)
    error = caught.value
    expected = sequence.path / relative
    assert error.path == expected, str(error)
    assert str(error).startswith(f"{expected}: ")
    assert "\n" not in str(error)
    assert re.search(problem, error.problem), error.problem


def test_not_a_directory(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(SequenceError, match="not a directory") as caught:
        validate_sequence(tmp_path / "file")
    assert caught.value.path == tmp_path / "file"
    with pytest.raises(SequenceError, match="does not exist"):
        validate_sequence(tmp_path / "nope")


def test_earliest_broken_frame_is_reported(sequence: Truth) -> None:
    for stem in ("000001", "000003"):
        truncate(f"rgb/{stem}.png")(sequence.path)
    with pytest.raises(SequenceError) as caught:
        validate_sequence(sequence.path, workers=4)
    assert caught.value.path.name == "000001.png"


def test_check_frames_false_skips_decoding(sequence: Truth) -> None:
    truncate("rgb/000002.png")(sequence.path)
    validate_sequence(sequence.path, check_frames=False)


def test_validator_writes_nothing(sequence: Truth) -> None:
    before = sorted((p, p.stat().st_mtime_ns) for p in sequence.path.rglob("*"))
    validate_sequence(sequence.path)
    assert sorted((p, p.stat().st_mtime_ns) for p in sequence.path.rglob("*")) == before
