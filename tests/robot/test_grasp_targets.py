import numpy as np
import trimesh

from egoaero.geometry.surface import SurfaceSamples
from egoaero.robot.grasp import grasp_targets

R = 0.03  # metres, the ball's radius


def _ball_at(T: int, centre: np.ndarray) -> tuple[SurfaceSamples, np.ndarray]:
    surface = SurfaceSamples.from_mesh(trimesh.creation.icosphere(4, R), 6000, np.random.default_rng(0))
    poses = np.tile(np.eye(4), (T, 1, 1))
    poses[:, :3, 3] = centre
    return surface, poses


def test_fingertips_in_contact_are_pressed_into_the_surface_and_the_others_keep_the_human_tips():
    T = 4
    centre = np.array([0.1, -0.05, 0.03])
    surface, poses = _ball_at(T, centre)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(T, 5, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    tips = centre + (R + 0.001) * d  # 1 mm outside, as contact_opt leaves a touching fingertip
    tips[:, 4] = centre + 0.06 * d[:, 4]  # the little finger 3 cm off the surface
    contact = np.zeros((T, 5), bool)
    contact[:, [0, 1, 4]] = True
    valid = np.ones(T, bool)
    valid[3] = False  # no object pose: nothing pressed
    g = grasp_targets(tips, contact, poses, valid, surface, squeeze=0.006)
    radius = np.linalg.norm(g.tips - centre, axis=-1)
    pressed = g.contact
    assert pressed[:3, :2].all() and not pressed[:, 2:].any() and not pressed[3].any()
    np.testing.assert_allclose(radius[pressed], R - 0.006, atol=0.001)
    # pressed toward the centre along the surface normal, from where the human touched
    direction = (g.tips - tips)[pressed]
    assert (np.einsum("ij,ij->i", direction / np.linalg.norm(direction, axis=1, keepdims=True), -d[pressed]) > 0.95).all()
    np.testing.assert_array_equal(g.tips[~pressed], tips[~pressed])
