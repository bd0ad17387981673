"""Implausible hand articulation per frame, from the 21 joints (MANO order) alone: hyperextended or sideways-bent
finger joints and bones whose length changes. Local contact corrections cannot repair these (the projection does
not re-solve the articulation), so they count in U_unresolved.

Per finger (index..little) the flexion plane is fixed to the palm: m = the metacarpal direction (wrist -> MCP),
a = m x palmar (the flexion axis), nu = a x m (toward the palm). Each bone's pitch in that plane is psi_k; the
flexion of joint k (MCP, PIP, DIP) is psi_k - psi_{k-1} (positive curls toward the palm, negative
hyperextends); its sideways angle is the change of the bone's elevation along a.
"""

from __future__ import annotations

import numpy as np

from egoaero.hand.skeleton import FINGER_KEYPOINTS
from egoaero.quality.config import ArticulationConfig

_CHECKED = ("index", "middle", "ring", "little")


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n < 1e-12, 1.0, n)


def joint_angles(joints: np.ndarray, hand: str = "right") -> tuple[np.ndarray, np.ndarray]:
    """Flexion and sideways angles of the index..little MCP, PIP and DIP joints.

    Args:
        joints: (T,21,3) MANO-order keypoints, any common frame, metres.
        hand: "right" or "left" (a left hand is the mirror image: its palm normal flips).

    Returns:
        flexion (T,4,3) degrees (positive toward the palm); sideways (T,4,3) degrees (MCP: abduction against the
        metacarpal; PIP, DIP: sideways bend of the hinge).
    """
    j = np.asarray(joints, float)
    sign = 1.0 if hand != "left" else -1.0
    x = _unit(j[:, 9] - j[:, 0])
    dorsal = _unit(sign * np.cross(x, j[:, 5] - j[:, 17]))
    palmar = -dorsal
    flex = np.zeros((len(j), 4, 3))
    side = np.zeros((len(j), 4, 3))
    for i, finger in enumerate(_CHECKED):
        kp = FINGER_KEYPOINTS[finger]
        m = _unit(j[:, kp[0]] - j[:, 0])
        a = _unit(np.cross(m, palmar))
        nu = np.cross(a, m)
        pitch, elev = [np.zeros(len(j))], [np.zeros(len(j))]
        for k in range(3):
            b = _unit(j[:, kp[k + 1]] - j[:, kp[k]])
            pitch.append(np.arctan2(np.einsum("ti,ti->t", b, nu), np.einsum("ti,ti->t", b, m)))
            elev.append(np.arcsin(np.clip(np.einsum("ti,ti->t", b, a), -1.0, 1.0)))
        for k in range(3):
            d = pitch[k + 1] - pitch[k]
            flex[:, i, k] = np.rad2deg((d + np.pi) % (2 * np.pi) - np.pi)
            side[:, i, k] = np.rad2deg(elev[k + 1] - elev[k])
    return flex, side


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """(T,20) lengths of the 20 finger bones (wrist->CMC/MCP and each phalanx), metres."""
    out = []
    for kp in FINGER_KEYPOINTS.values():
        chain = (0,) + kp
        for a, b in zip(chain[:-1], chain[1:]):
            out.append(np.linalg.norm(joints[:, b] - joints[:, a], axis=-1))
    return np.stack(out, axis=1)


def implausible_articulation(joints: np.ndarray, valid: np.ndarray, hand: str, cfg: ArticulationConfig
                             ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per-frame implausible articulation on the valid frames.

    Args:
        joints: (T,21,3) metres; valid: (T,) bool.

    Returns:
        failed (T,) bool and its causes, each (T,) bool: hyperextension, overflexion, sideways, bone_length.
    """
    T = len(joints)
    valid = np.asarray(valid, bool) & np.isfinite(joints).all(axis=(1, 2))
    zeros = np.zeros(T, bool)
    causes = {"hyperextension": zeros.copy(), "overflexion": zeros.copy(), "sideways": zeros.copy(),
              "bone_length": zeros.copy()}
    if valid.any():
        flex, side = joint_angles(joints[valid], hand)
        lo, hi = np.asarray(cfg.flexion_min_deg), np.asarray(cfg.flexion_max_deg)
        causes["hyperextension"][valid] = (flex < lo).any(axis=(1, 2))
        causes["overflexion"][valid] = (flex > hi).any(axis=(1, 2))
        limit = np.array([cfg.abduction_max_deg, cfg.lateral_max_deg, cfg.lateral_max_deg])
        causes["sideways"][valid] = (np.abs(side) > limit).any(axis=(1, 2))
        lengths = bone_lengths(joints[valid])
        ref = np.median(lengths, axis=0)
        rel = np.abs(lengths - ref) / np.maximum(ref, 1e-6)
        causes["bone_length"][valid] = (rel > cfg.bone_length_tolerance).any(axis=1)
    failed = np.zeros(T, bool)
    for mask in causes.values():
        failed |= mask
    return failed, causes
