import numpy as np
import pytest

from egoaero.contact.config import ContactConfig
from egoaero.contact.gaps import batched_signed_distances
from egoaero.contact.rollback import finger_rollback, global_rollback, penetration_pushback
import _contact_scene as _scene

CFG = ContactConfig()


def _sunk_finger(depth: float, finger: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(1,V,3) the rest hand touching the block, one finger pushed `depth` metres into it (chain-weighted, the
    shape an articulation error gives), and the poses."""
    verts, _ = _scene.hovering_hand(1, 0.0)
    reg = _scene.regions()
    alpha = reg.chain_weight * (reg.finger == finger)
    verts = verts.astype(float) - alpha[None, :, None] * np.array([0.0, 0.0, depth])
    return verts, _scene.object_poses(1)


def _deepest(verts, poses, sel=slice(None)) -> float:
    s, _ = batched_signed_distances(verts[:, sel], poses, _scene.surface(), 0.02)
    return float(max(-s.min(), 0.0))


def test_finger_rollback_frees_a_sunk_finger_and_leaves_the_others():
    verts, poses = _sunk_finger(0.012)
    reg = _scene.regions()
    assert _deepest(verts, poses) > 0.01
    out = finger_rollback(verts, poses, _scene.surface(), reg.finger, reg.chain_weight, np.zeros((1, 5, 3)), CFG)
    rest, _ = _sunk_finger(0.0)
    ref = finger_rollback(rest, poses, _scene.surface(), reg.finger, reg.chain_weight, np.zeros((1, 5, 3)), CFG)
    assert not ref[0, 2].any()
    np.testing.assert_array_equal(out[0, [0, 1, 3, 4]], ref[0, [0, 1, 3, 4]])  # only the sunk finger changes
    assert out[0, 2, 2] > 0.004  # out of the block, up its top normal
    moved = verts + (reg.chain_weight * (reg.finger >= 0))[None, :, None] * out[:, np.clip(reg.finger, 0, 4)]
    assert _deepest(moved, poses, reg.finger == 2) < CFG.penetration_epsilon + 0.002


def test_finger_rollback_shares_the_local_bound_with_the_contact_offsets():
    verts, poses = _sunk_finger(0.03)
    reg = _scene.regions()
    base = np.zeros((1, 5, 3))
    base[0, 2] = [0.0, 0.012, 0.0]
    out = finger_rollback(verts, poses, _scene.surface(), reg.finger, reg.chain_weight, base, CFG)
    assert np.linalg.norm(base + out, axis=-1).max() == pytest.approx(CFG.max_finger_offset)


def test_global_rollback_iterates_toward_the_deepest_points_within_r_max():
    verts, _ = _scene.hovering_hand(1, -0.006)
    verts = verts.astype(float)
    poses = _scene.object_poses(1)
    s, n = batched_signed_distances(verts, poses, _scene.surface(), CFG.pushback_radius)
    one = penetration_pushback(s, n, CFG)
    two = global_rollback(verts, poses, _scene.surface(), CFG)
    assert CFG.rollback_iterations == 2 and two[0, 2] > one[0, 2] > 0
    assert _deepest(verts + two[:, None], poses) < _deepest(verts + one[:, None], poses)
    deep, _ = _scene.hovering_hand(1, -0.03)
    assert np.linalg.norm(global_rollback(deep.astype(float), poses, _scene.surface(), CFG)) <= CFG.max_pushback + 1e-12
