"""The surface-of-revolution prior on generated partial surfaces: a cylinder's (upright, lying, held tilted) and
a cup's unseen back and a ball's underside are found; a box, a half cylinder and a cup's handle are not turned."""

from __future__ import annotations

import numpy as np

from egoaero.recon.completion import oriented_normals
from egoaero.recon.symmetry import SymmetryConfig, normal_axis, revolution_prior

CFG = SymmetryConfig()
AXES = np.eye(3)  # the field's natural axes: z up
RADIUS = 0.033


def _cylinder_front(rng: np.random.Generator, n: int = 6000, arc_deg: float = 170.0, tilt_deg: float = 0.0,
                    noise: float = 3e-4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on the front `arc_deg` of a cylinder (radius 33 mm, height 0.2 m) about an axis through
    (0.01, -0.02, 0) tilted by tilt_deg about x; returns points, the axis origin and direction."""
    a = np.radians(rng.uniform(-arc_deg / 2, arc_deg / 2, n)) - np.pi / 2  # facing a camera at -y
    h = rng.uniform(-0.1, 0.1, n)
    p = np.stack([RADIUS * np.cos(a), RADIUS * np.sin(a), h], axis=1) + rng.normal(0, noise, (n, 3))
    t = np.radians(tilt_deg)
    R = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    origin = np.array([0.01, -0.02, 0.0])
    return p @ R.T + origin, origin, R[:, 2]


def _normals(surface: np.ndarray, camera: tuple[float, float, float] = (0.0, -1.0, 0.0)) -> np.ndarray:
    """The points' outward normals as the stage estimates them: facing a camera at `camera` (metres)."""
    toward = np.asarray(camera) - surface
    return oriented_normals(surface, toward / np.linalg.norm(toward, axis=1, keepdims=True), CFG.normal_neighbours)


def _prior(surface: np.ndarray, seen_past=None, cfg: SymmetryConfig = CFG,
           camera: tuple[float, float, float] = (0.0, -1.0, 0.0)):
    return revolution_prior(surface, _normals(surface, camera), AXES, seen_past or _never_seen_past, cfg)


def _never_seen_past(points: np.ndarray) -> np.ndarray:
    return np.zeros(len(points), bool)


def _distance_to_axis(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
    rel = points - origin
    return np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)


def test_a_cylinder_seen_from_the_front_gets_its_back():
    rng = np.random.default_rng(0)
    surface, origin, axis = _cylinder_front(rng, tilt_deg=4.0)
    prior = _prior(surface)
    assert prior is not None
    assert np.degrees(np.arccos(abs(prior.axis @ axis))) < 1.0
    assert _distance_to_axis(prior.origin[None], origin, axis)[0] < 1e-3
    assert prior.inliers.mean() > 0.95
    r = _distance_to_axis(prior.completion.points, origin, axis)
    assert np.percentile(np.abs(r - RADIUS), 95) < 1.5e-3
    # the back the camera never saw (y > axis) is covered
    back = (prior.completion.points - origin)[:, 1] > 0.02
    assert back.mean() > 0.3
    # the copies' normals are turned with them: outward, away from the axis
    rel = prior.completion.points - origin
    radial = rel - np.outer(rel @ axis, axis)
    assert np.mean(np.einsum("ij,ij->i", prior.completion.normals, radial) > 0) > 0.98


def test_a_cylinder_lying_on_the_table_is_turned_about_its_long_axis():
    rng = np.random.default_rng(1)
    surface, _, _ = _cylinder_front(rng)
    lying = surface[:, [2, 0, 1]]  # the cylinder's axis along x, the camera still in front
    prior = _prior(lying, camera=(0.0, 0.0, -1.0))
    assert prior is not None and abs(prior.axis[0]) > 0.999


def test_a_cylinder_held_tilted_is_found_by_its_normals():
    # 50 deg off every natural axis (no table: the up axis is the camera's): only the normals' axis fits.
    rng = np.random.default_rng(6)
    CAMERA_50 = (0.0, -np.cos(np.radians(50)), -np.sin(np.radians(50)))  # the front turned with it
    surface, origin, axis = _cylinder_front(rng, tilt_deg=50.0)
    estimated = normal_axis(surface, _normals(surface, CAMERA_50), CFG)
    assert estimated is not None and np.degrees(np.arccos(abs(estimated @ axis))) < 1.0
    prior = _prior(surface, camera=CAMERA_50)
    assert prior is not None and prior.radius is None
    assert np.degrees(np.arccos(abs(prior.axis @ axis))) < 1.0
    assert np.percentile(np.abs(_distance_to_axis(prior.completion.points, origin, axis) - RADIUS), 95) < 1.5e-3


def test_a_ball_seen_from_above_gets_its_underside():
    rng = np.random.default_rng(7)
    centre, radius = np.array([0.01, 0.0, 0.02]), 0.036
    d = rng.normal(size=(12000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    surface = centre + radius * d[d[:, 2] > 0.1] + rng.normal(0, 3e-4, (int((d[:, 2] > 0.1).sum()), 3))
    assert normal_axis(surface, _normals(surface, (0.0, 0.0, 1.0)), CFG) is None  # every axis through the centre fits its normals
    prior = _prior(surface, camera=(0.0, 0.0, 1.0))
    assert prior is not None and prior.radius is not None and abs(prior.radius - radius) < 1e-3
    assert np.linalg.norm(prior.origin - centre) < 1e-3
    below = prior.completion.points[:, 2] < centre[2] - 0.5 * radius  # the half no camera above saw
    assert below.mean() > 0.15
    assert np.abs(np.linalg.norm(prior.completion.points - centre, axis=1) - radius).max() < 1.5e-3


def test_a_box_is_no_surface_of_revolution():
    rng = np.random.default_rng(2)
    half = np.array([0.04, 0.03, 0.05])
    faces = []
    for axis, sign in [(0, -1), (1, -1), (2, 1)]:  # the three faces a camera in front, left and above sees
        p = rng.uniform(-half, half, (3000, 3))
        p[:, axis] = sign * half[axis]
        faces.append(p)
    surface = np.concatenate(faces) + rng.normal(0, 3e-4, (9000, 3))

    def outside_box(points: np.ndarray) -> np.ndarray:
        return np.any(np.abs(points) > half + 1e-3, axis=1)
    assert _prior(surface, outside_box, camera=(-1.0, -1.0, 1.0)) is None


def test_space_the_views_saw_past_overrules_the_prior():
    # A half cylinder (a trough standing upright): the front is all there is, the views saw past its back.
    rng = np.random.default_rng(3)
    surface, origin, _ = _cylinder_front(rng)

    def behind_axis(points: np.ndarray) -> np.ndarray:
        return points[:, 1] > origin[1] + 2e-3
    assert _prior(surface, behind_axis) is None
    assert _prior(surface) is not None


def test_a_cups_handle_is_not_turned_into_a_ring():
    rng = np.random.default_rng(4)
    body, origin, axis = _cylinder_front(rng, n=8000, arc_deg=200.0)
    t = rng.uniform(-np.pi / 2, np.pi / 2, 800)  # a handle: a half ring sticking out at -x, in the x-z plane
    handle = origin + np.stack([-RADIUS - 0.02 - 0.02 * np.cos(t), rng.normal(0, 0.003, 800), 0.04 * np.sin(t)], 1)
    prior = _prior(np.concatenate([body, handle]))
    assert prior is not None
    assert not prior.inliers[len(body):].any()
    r = _distance_to_axis(prior.completion.points, origin, axis)
    assert np.mean(r > RADIUS + 0.005) < 0.01


def test_the_prior_is_deterministic_and_can_be_switched_off():
    rng = np.random.default_rng(5)
    surface, _, _ = _cylinder_front(rng)
    a = _prior(surface)
    b = _prior(surface)
    assert a is not None and b is not None and np.array_equal(a.completion.points, b.completion.points)
    off = SymmetryConfig(enabled=False)
    assert _prior(surface, cfg=off) is None
