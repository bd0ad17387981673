from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from egoaero.io import (
    atomic_directory,
    atomic_save_npy,
    atomic_save_npz,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_png,
    atomic_write_text,
)


def entries(directory: Path) -> list[str]:
    return sorted(path.name for path in directory.iterdir())


def test_file_writes_round_trip(tmp_path: Path) -> None:
    atomic_write_bytes(tmp_path / "a" / "b.bin", b"\x00\x01")
    atomic_write_text(tmp_path / "t.txt", "héllo\n")
    atomic_save_npy(tmp_path / "x.npy", np.arange(6.0).reshape(2, 3))
    atomic_save_npz(tmp_path / "y.npz", path=np.ones(3), joints=np.zeros((2, 21, 3)))

    assert (tmp_path / "a" / "b.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "t.txt").read_text(encoding="utf-8") == "héllo\n"
    np.testing.assert_array_equal(np.load(tmp_path / "x.npy"), np.arange(6.0).reshape(2, 3))
    with np.load(tmp_path / "y.npz") as npz:
        assert sorted(npz.files) == ["joints", "path"]
    assert entries(tmp_path) == ["a", "t.txt", "x.npy", "y.npz"]


def test_file_gets_umask_permissions_not_0600(tmp_path: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    atomic_write_text(tmp_path / "f.txt", "x")
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o666 & ~umask


def test_json_is_sorted_indented_and_takes_numpy(tmp_path: Path) -> None:
    atomic_write_json(tmp_path / "m.json", {"b": np.float32(1.5), "a": np.arange(2), "c": {"z": 1, "y": np.int64(2)}})
    text = (tmp_path / "m.json").read_text()
    assert json.loads(text) == {"a": [0, 1], "b": 1.5, "c": {"y": 2, "z": 1}}
    assert text == json.dumps(json.loads(text), sort_keys=True, indent=2) + "\n"


def test_json_nan_is_an_error_naming_the_key_and_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "m.json"
    atomic_write_json(target, {"ok": 1})
    with pytest.raises(ValueError, match=r"object\.add_auc = nan"):
        atomic_write_json(target, {"object": {"add_auc": float("nan")}})
    with pytest.raises(ValueError, match=r"rows\[1\] = inf"):
        atomic_write_json(target, {"rows": [1.0, np.float64("inf")]})
    assert json.loads(target.read_text()) == {"ok": 1}
    assert entries(tmp_path) == ["m.json"]


def test_failed_write_keeps_old_content_and_leaves_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "data.npy"
    atomic_save_npy(target, np.arange(3))
    with pytest.raises(ValueError):
        atomic_save_npy(target, np.array([object()]))  # pickling is refused half-way through the write
    np.testing.assert_array_equal(np.load(target), np.arange(3))
    assert entries(tmp_path) == ["data.npy"]


def test_png_takes_rgb_and_writes_bgr(tmp_path: Path) -> None:
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 0] = 200  # red
    atomic_write_png(tmp_path / "c.png", rgb)
    atomic_write_png(tmp_path / "d.png", np.full((4, 5), 1234, np.uint16))
    atomic_write_png(tmp_path / "m.png", np.eye(4, 5, dtype=bool))
    assert cv2.imread(str(tmp_path / "c.png"))[0, 0].tolist() == [0, 0, 200]
    assert cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_UNCHANGED).dtype == np.uint16
    assert set(np.unique(cv2.imread(str(tmp_path / "m.png"), cv2.IMREAD_UNCHANGED))) == {0, 255}


def test_directory_appears_only_on_clean_exit(tmp_path: Path) -> None:
    final = tmp_path / "out"
    with atomic_directory(final) as temp:
        (temp / "f.txt").write_text("new")
        assert not final.exists()
        assert temp.parent == tmp_path
    assert (final / "f.txt").read_text() == "new"
    assert entries(tmp_path) == ["out"]


def test_directory_replaces_an_old_one(tmp_path: Path) -> None:
    final = tmp_path / "out"
    (final / "sub").mkdir(parents=True)
    (final / "sub" / "old.txt").write_text("old")
    with atomic_directory(final) as temp:
        (temp / "new.txt").write_text("new")
    assert entries(final) == ["new.txt"]
    assert entries(tmp_path) == ["out"]


def test_directory_replaces_a_file(tmp_path: Path) -> None:
    final = tmp_path / "out"
    final.write_text("a file")
    with atomic_directory(final) as temp:
        (temp / "new.txt").write_text("new")
    assert entries(final) == ["new.txt"]


def test_directory_exception_leaves_nothing_and_keeps_the_old_one(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError), atomic_directory(tmp_path / "fresh") as temp:
        (temp / "half.txt").write_text("partial")
        raise RuntimeError("killed")
    assert entries(tmp_path) == []

    final = tmp_path / "out"
    final.mkdir()
    (final / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_directory(final) as temp:
        (temp / "half.txt").write_text("partial")
        raise KeyboardInterrupt
    assert entries(tmp_path) == ["out"]
    assert entries(final) == ["old.txt"]
