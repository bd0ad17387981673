"""Hand providers: where the per-frame camera-frame hand comes from (`hand.provider`).

given       hand/estimates.npz (any estimator). MANO parameters (mano_pose, mano_betas, mano_transl) are posed by
            MANO with the sequence-level mean shape beta-bar when hand.mano_model_path is set; otherwise given
            vertices of the open hand's topology are used as they are; otherwise the open hand is fitted to the
            joints (egoaero.hand.fit), so a mesh with regions and finger-chain weights exists in every case.
hawor_file  HaWoR's camera-frame MANO output (see HAWOR_ARRAYS), posed by MANO with beta-bar (the paper).
gt          the oracle: gt/hand_joints.npy and gt/hand_vertices.npy (or the open hand fitted to the joints).

These functions take arrays; reading the files is the stage's job (egoaero.pipeline.hand).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from egoaero.config import ConfigError
from egoaero.hand.config import HandConfig
from egoaero.hand.fit import estimate_scale, fit_open_hand
from egoaero.hand.model import HandShape, OpenHand
from egoaero.hand.regions import HandRegions
from egoaero.hand.skeleton import NUM_KEYPOINTS
from egoaero.io.hand_estimates import HandEstimates, bool_like

# HaWoR output file (hand.hawor_file), one npz, camera frame (OpenCV), per frame t of the sequence:
#   global_orient (T,3) axis-angle radians, hand_pose (T,45) axis-angle radians (15 joints, MANO order, absolute
#   unless hand.flat_hand_mean is false), betas (T,10), transl (T,3) metres; optional valid (T,) bool (default:
#   the frames whose arrays are all finite).
HAWOR_ARRAYS: dict[str, int] = {"global_orient": 3, "hand_pose": 45, "betas": 10, "transl": 3}

MODEL_OPEN_HAND = "open_hand"  # vertices given in the open hand's topology
MODEL_OPEN_HAND_FIT = "open_hand_fit"  # the open hand fitted to joints
MODEL_MANO = "mano"
MODEL_NONE = "none"


@dataclass(frozen=True)
class HandTrack:
    """A hand for every frame, camera frame (OpenCV), metres.

    vertices: (T,V,3), joints: (T,21,3) MANO keypoint order; NaN where not valid. valid: (T,) bool.
    faces: (F,3) int wound outward. regions: per-vertex labels, fingers, finger-chain weights (V,).
    model: which model produced the vertices (MODEL_*); source: one line saying where the hand came from.
    mano: for MODEL_MANO, pose (T,48) radians, betas (10,) the mean shape beta-bar, transl (T,3) metres.
    """

    vertices: np.ndarray
    joints: np.ndarray
    valid: np.ndarray
    faces: np.ndarray
    regions: HandRegions
    model: str
    source: str
    mano: dict[str, np.ndarray] | None = None

    @property
    def num_frames(self) -> int:
        return len(self.valid)


def require_mano(cfg: HandConfig, why: str) -> None:
    """ConfigError (one line) when MANO is needed and hand.mano_model_path is not set."""
    if not cfg.mano_model_path:
        raise ConfigError(f"params: hand.mano_model_path is empty; {why} needs MANO: set it to MANO_RIGHT.pkl "
                          "(or its folder) from https://mano.is.tue.mpg.de and pip install 'egoaero[mano]'")


def _open_hand_regions(hand: OpenHand, is_rhand: bool) -> tuple[np.ndarray, HandRegions]:
    faces = hand.faces if is_rhand else hand.faces[:, ::-1].copy()  # a mirrored mesh has the opposite winding
    return faces, hand.regions


def empty_track(num_frames: int, source: str, is_rhand: bool = True) -> HandTrack:
    """All frames invalid (NaN), with the open hand's topology so every output keeps its shape."""
    hand = OpenHand()
    faces, regions = _open_hand_regions(hand, is_rhand)
    return HandTrack(vertices=np.full((num_frames, hand.num_vertices, 3), np.nan),
                     joints=np.full((num_frames, NUM_KEYPOINTS, 3), np.nan), valid=np.zeros(num_frames, bool),
                     faces=faces, regions=regions, model=MODEL_NONE, source=source)


def fitted_track(joints: np.ndarray, valid: np.ndarray, cfg: HandConfig, is_rhand: bool, source: str) -> HandTrack:
    """The open hand fitted to joints (T,21,3) on valid (T,) frames."""
    fit = fit_open_hand(joints, valid, cfg.fit, is_rhand)
    return HandTrack(vertices=fit.vertices, joints=fit.joints, valid=valid.copy(), faces=fit.faces,
                     regions=fit.hand.regions, model=MODEL_OPEN_HAND_FIT,
                     source=f"{source}; open hand fitted to the joints (scale {fit.hand.shape.scale:.3f}, "
                            f"median joint residual {np.nanmedian(fit.residual_mm) if valid.any() else 0:.2f} mm)")


def mesh_track(vertices: np.ndarray, joints: np.ndarray, valid: np.ndarray, cfg: HandConfig, is_rhand: bool,
               source: str) -> HandTrack:
    """Given vertices (T,V,3): used as they are when they have the open hand's topology, else the open hand is
    fitted to the joints (a mesh without faces or regions would be of no use downstream)."""
    if vertices.shape[1] != OpenHand().num_vertices:
        return fitted_track(joints, valid, cfg, is_rhand, f"{source} (its {vertices.shape[1]}-vertex mesh has "
                                                          "no known topology)")
    hand = OpenHand(HandShape(scale=estimate_scale(joints * np.array([1.0 if is_rhand else -1.0, 1, 1]), valid)))
    faces, regions = _open_hand_regions(hand, is_rhand)
    v, j = vertices.astype(np.float64).copy(), joints.astype(np.float64).copy()
    v[~valid], j[~valid] = np.nan, np.nan
    return HandTrack(vertices=v, joints=j, valid=valid.copy(), faces=faces, regions=regions, model=MODEL_OPEN_HAND,
                     source=f"{source}; open-hand vertices as given")


def mano_track(pose: np.ndarray, betas: np.ndarray, transl: np.ndarray, valid: np.ndarray, cfg: HandConfig,
               is_rhand: bool, source: str) -> HandTrack:
    """MANO posed with the sequence-level mean shape beta-bar (the mean of betas (T,10) over valid frames).

    pose: (T,48) axis-angle radians (global orientation first); transl: (T,3) metres, camera frame.
    """
    from egoaero.hand.mano import load_mano
    from egoaero.hand.skinned_regions import regions_from_skinning

    require_mano(cfg, source)
    mano = load_mano(cfg.mano_model_path, is_rhand=is_rhand, flat_hand_mean=cfg.flat_hand_mean, device=cfg.device)
    beta_bar = betas[valid].mean(axis=0) if valid.any() else np.zeros(betas.shape[1])
    T = len(valid)
    vertices = np.full((T, mano.num_vertices, 3), np.nan)
    joints = np.full((T, NUM_KEYPOINTS, 3), np.nan)
    if valid.any():
        state = mano.forward(pose[valid], beta_bar, transl[valid])
        vertices[valid], joints[valid] = state.vertices, state.joints
    rest = mano.forward(np.zeros(48), beta_bar, np.zeros(3))
    weights = mano.layer.lbs_weights.detach().cpu().numpy()
    regions = regions_from_skinning(rest.vertices, mano.faces, weights.argmax(axis=1), rest.joints, is_rhand)
    p, tr = pose.astype(np.float64).copy(), transl.astype(np.float64).copy()
    p[~valid], tr[~valid] = np.nan, np.nan
    return HandTrack(vertices=vertices, joints=joints, valid=valid.copy(), faces=mano.faces, regions=regions,
                     model=MODEL_MANO, source=f"{source}; MANO with the mean shape beta-bar",
                     mano={"pose": p, "betas": beta_bar, "transl": tr})


def from_estimates(est: HandEstimates, cfg: HandConfig, is_rhand: bool) -> HandTrack:
    """Provider `given`: hand/estimates.npz."""
    source = "hand/estimates.npz"
    has_mano = est.mano_pose is not None and est.mano_betas is not None and est.mano_transl is not None
    if has_mano and cfg.mano_model_path:
        return mano_track(est.mano_pose, est.mano_betas, est.mano_transl, est.valid, cfg, is_rhand, source)
    if est.vertices is not None:
        return mesh_track(est.vertices, est.joints, est.valid, cfg, is_rhand, source)
    return fitted_track(est.joints, est.valid, cfg, is_rhand, source)


def from_hawor(arrays: dict[str, Any], num_frames: int, cfg: HandConfig, is_rhand: bool, name: str) -> HandTrack:
    """Provider `hawor_file`: the arrays of HaWoR's npz (HAWOR_ARRAYS, optional valid); ValueError naming the
    array when one is missing or has the wrong shape."""
    for key, width in HAWOR_ARRAYS.items():
        if key not in arrays:
            raise ValueError(f"no '{key}' array (a HaWoR file holds {', '.join(HAWOR_ARRAYS)} and optionally valid)")
        shape = np.shape(arrays[key])
        if shape != (num_frames, width):
            raise ValueError(f"{key} has shape {shape}; expected ({num_frames}, {width}) (T = the number of frames)")
    a = {k: np.asarray(arrays[k], dtype=np.float64) for k in HAWOR_ARRAYS}
    finite = np.all([np.isfinite(v).all(axis=1) for v in a.values()], axis=0)
    if "valid" in arrays:
        valid = bool_like("valid", np.asarray(arrays["valid"]))
        if valid.shape != (num_frames,):
            raise ValueError(f"valid has shape {valid.shape}; expected ({num_frames},)")
        valid = valid & finite
    else:
        valid = finite
    pose = np.concatenate([a["global_orient"], a["hand_pose"]], axis=1)
    return mano_track(np.nan_to_num(pose), np.nan_to_num(a["betas"]), np.nan_to_num(a["transl"]), valid, cfg,
                      is_rhand, name)


def from_gt(joints: np.ndarray, vertices: np.ndarray | None, cfg: HandConfig, is_rhand: bool) -> HandTrack:
    """Provider `gt` (oracle): gt/hand_joints (T,21,3) and optional gt/hand_vertices (T,V,3), camera frame."""
    valid = np.isfinite(joints).all(axis=(1, 2))
    if vertices is None:
        return fitted_track(joints, valid, cfg, is_rhand, "gt/hand_joints.npy (oracle)")
    return mesh_track(vertices, joints, valid, cfg, is_rhand, "gt/hand_vertices.npy (oracle)")
