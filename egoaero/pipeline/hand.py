"""Stage `hand`: the camera-frame hand mesh and joints of every frame, with the paper's RGB-D global translation
correction (egoaero.hand.depth_correction).

Inputs: the provider's hand (hand.provider: hand/estimates.npz, a HaWoR file or gt/), the depth frames (streamed,
one frame at a time), masks/hand and masks/object when the sequence has them.
Outputs (egoaero.pipeline.outputs HAND_*): joints before and after the correction, validity, corrected vertices,
the mesh's faces and regions, the per-frame correction with its inlier counts, the interpolated-frame flags and,
for MANO, its parameters. A sequence without hand/estimates.npz gets all-invalid outputs (a depth-only recording
still runs through the later stages).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from egoaero.cli_support import progress_printer
from egoaero.config import build_section
from egoaero.hand.config import HandConfig
from egoaero.hand.depth_correction import correct_frame, smooth_corrections
from egoaero.hand.interpolate import interpolate_gaps
from egoaero.hand.providers import HandTrack, empty_track, from_estimates, from_gt, from_hawor, require_mano
from egoaero.io import Sequence, SequenceError, atomic_save_npy, atomic_save_npz, iter_frames
from egoaero.pipeline import outputs
from egoaero.pipeline.stage import Stage, StageContext

NO_ESTIMATES = "none: the sequence has no hand/estimates.npz"


def hand_config(params: dict[str, Any]) -> HandConfig:
    """The `hand` section of params as a HandConfig (every key required, types checked)."""
    return build_section(HandConfig, params, "hand")


def check_provider(cfg: HandConfig) -> None:
    """Fail at start, with one line, when the provider cannot run (MANO path or package missing)."""
    if cfg.provider == "hawor_file":
        require_mano(cfg, "hand.provider=hawor_file")
        from egoaero.hand.mano import import_smplx, resolve_model_path

        import_smplx()
        resolve_model_path(cfg.mano_model_path)


def _hawor_path(seq: Sequence, cfg: HandConfig) -> Path:
    path = Path(cfg.hawor_file).expanduser()
    return path if path.is_absolute() else seq.path / path


def load_track(seq: Sequence, cfg: HandConfig) -> HandTrack:
    """The provider's hand for every frame of the sequence (before interpolation and correction)."""
    is_rhand = seq.meta.hand != "left"
    T = seq.num_frames
    if cfg.provider == "gt":
        if seq.gt is None or seq.gt.hand_joints is None:
            raise SequenceError(seq.path / "gt" / "hand_joints.npy", "missing (hand.provider=gt needs it)")
        return from_gt(seq.gt.hand_joints, seq.gt.hand_vertices, cfg, is_rhand)
    if cfg.provider == "hawor_file":
        path = _hawor_path(seq, cfg)
        try:
            with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except FileNotFoundError:
            raise SequenceError(path, "missing (hand.provider=hawor_file reads it; set hand.hawor_file)") from None
        except (OSError, ValueError, EOFError) as err:
            raise SequenceError(path, f"unreadable as .npz ({err})") from None
        try:
            return from_hawor(arrays, T, cfg, is_rhand, str(path.name))
        except ValueError as err:
            raise SequenceError(path, str(err)) from None
    est = seq.hand_estimates()
    if est is None:
        return empty_track(T, NO_ESTIMATES, is_rhand)
    return from_estimates(est, cfg, is_rhand)


@dataclass(frozen=True)
class HandResult:
    """The stage's result: joints_before, joints (T,21,3) and vertices (T,V,3) camera frame, metres (NaN where
    not valid); valid, interpolated (T,) bool; delta (T,3) applied correction, delta_raw (T,3) per-frame
    estimate, metres; inliers, candidates (T,) int; the track (faces, regions, model, MANO parameters)."""

    track: HandTrack
    joints_before: np.ndarray
    joints: np.ndarray
    vertices: np.ndarray
    valid: np.ndarray
    interpolated: np.ndarray
    delta: np.ndarray
    delta_raw: np.ndarray
    inliers: np.ndarray
    candidates: np.ndarray
    seconds: dict[str, float]


def estimate_hand(seq: Sequence, cfg: HandConfig, progress: Callable[[int, int], None] | None = None) -> HandResult:
    """Provider -> short-gap interpolation -> per-frame depth correction (streamed) -> temporal smoothing."""
    t0 = time.perf_counter()
    track = load_track(seq, cfg)
    t1 = time.perf_counter()
    filled = interpolate_gaps(track.vertices, track.joints, track.valid, cfg.max_gap)
    T = track.num_frames
    valid = filled.valid
    delta_raw = np.full((T, 3), np.nan)
    inliers = np.zeros(T, np.int64)
    candidates = np.zeros(T, np.int64)
    dc = cfg.depth_correction
    if dc.enabled and valid.any():
        K = seq.K
        first, last = int(np.flatnonzero(valid)[0]), int(np.flatnonzero(valid)[-1]) + 1
        for frame in iter_frames(seq, first, last):
            t = frame.index
            if valid[t]:
                c = correct_frame(filled.vertices[t], track.faces, frame.depth, K, frame.hand_mask,
                                  frame.object_mask, dc)
                delta_raw[t], inliers[t], candidates[t] = c.delta, c.inliers, c.candidates
            if progress is not None:
                progress(t + 1, T)
        delta = smooth_corrections(delta_raw, valid, dc.smoothing)
    else:
        delta = np.where(valid[:, None], 0.0, np.nan)
    t2 = time.perf_counter()
    shift = np.where(valid[:, None], delta, 0.0)
    mano = track.mano
    if mano is not None:
        # Translation only, as for the mesh (frames filled by interpolation have no MANO parameters: NaN).
        track = replace(track, mano={**mano, "transl": mano["transl"] + shift})
    return HandResult(track=track, joints_before=filled.joints, joints=filled.joints + shift[:, None],
                      vertices=filled.vertices + shift[:, None], valid=valid, interpolated=filled.interpolated,
                      delta=delta, delta_raw=delta_raw, inliers=inliers, candidates=candidates,
                      seconds={"provider": round(t1 - t0, 3), "depth_correction": round(t2 - t1, 3)})


def corrected_hand(ctx: StageContext, T: int, instead: str = "") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage hand's outputs as later stages read them: joints (T,21,3) after the depth correction, camera frame,
    metres; valid (T,) bool; interpolated (T,) bool. A missing file names the stage to run (or `instead`); arrays
    of the wrong shape for a sequence of T frames are one SequenceError."""
    joints, valid, interpolated = (np.load(ctx.need(rel, instead)) for rel in (
        outputs.HAND_JOINTS_AFTER, outputs.HAND_VALID, outputs.HAND_INTERPOLATED))
    if joints.shape != (T, 21, 3) or valid.shape != (T,) or interpolated.shape != (T,):
        raise SequenceError(ctx.run.root / outputs.HAND_JOINTS_AFTER,
                            f"expected ({T}, 21, 3) joints and ({T},) valid and interpolated flags, got "
                            f"{joints.shape}, {valid.shape} and {interpolated.shape}: rerun stage hand")
    return joints, valid.astype(bool), interpolated.astype(bool)


def _hand(ctx: StageContext) -> dict[str, Any]:
    cfg = hand_config(ctx.params)
    check_provider(cfg)
    seq = Sequence.open(ctx.sequence)
    r = estimate_hand(seq, cfg, progress_printer("hand"))
    atomic_save_npy(ctx.output(outputs.HAND_JOINTS_BEFORE), r.joints_before)
    atomic_save_npy(ctx.output(outputs.HAND_JOINTS_AFTER), r.joints)
    atomic_save_npy(ctx.output(outputs.HAND_VALID), r.valid)
    atomic_save_npy(ctx.output(outputs.HAND_VERTICES), r.vertices.astype(np.float32))
    atomic_save_npy(ctx.output(outputs.HAND_INTERPOLATED), r.interpolated)
    regions = r.track.regions
    atomic_save_npz(ctx.output(outputs.HAND_MESH), faces=r.track.faces, label=regions.label, finger=regions.finger,
                    chain_weight=regions.chain_weight, model=np.array(r.track.model))
    atomic_save_npz(ctx.output(outputs.HAND_CORRECTION), delta=r.delta, delta_raw=r.delta_raw, inliers=r.inliers,
                    candidates=r.candidates)
    if r.track.mano is not None:
        atomic_save_npz(ctx.output(outputs.HAND_MANO), **r.track.mano)
    trusted = np.isfinite(r.delta_raw).all(axis=1)
    record: dict[str, Any] = {
        "frames": seq.num_frames, "provider": cfg.provider, "model": r.track.model,
        "hand": r.track.source, "valid_frames": int(r.valid.sum()), "interpolated_frames": int(r.interpolated.sum()),
        "corrected_frames": int(trusted.sum()), "seconds_by_part": r.seconds,
    }
    if trusted.any():
        record["inliers_median"] = float(np.median(r.inliers[trusted]))
        record["delta_median_mm"] = [round(float(v), 2) for v in 1e3 * np.median(r.delta[r.valid], axis=0)]
    return record


HAND = Stage("hand", _hand)
