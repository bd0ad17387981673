"""TSDFVolume against analytic depth images of a sphere (radius 4 cm, 40 cm in front of a 640x480 camera)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from scipy.spatial import cKDTree

from egoaero.geometry.camera import project
from egoaero.object.field import ObjectField
from egoaero.object.observation import ObservationConfig, observe
from egoaero.object.tsdf import TSDFVolume

W, H = 640, 480
K = np.array([[605.0, 0.0, 319.5], [0.0, 605.0, 239.5], [0.0, 0.0, 1.0]])
RADIUS = 0.04
DISTANCE = 0.4
BACKGROUND = 0.7  # a wall behind the sphere, metres: gives free-space carving something to measure
VOXEL = 0.0015
TRUNC = 0.006


def rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def pose(R: np.ndarray) -> np.ndarray:
    """(4,4) object-to-camera: the sphere's centre (object origin) 40 cm in front of the camera."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [0.0, 0.0, DISTANCE]
    return T


# Six views that put each object axis (+-x, +-y, +-z) in front of the camera: the whole sphere is seen.
SIX_VIEWS = [pose(rot("y", a)) for a in (0, 90, 180, 270)] + [pose(rot("x", a)) for a in (90, -90)]


def render(T_obj_to_cam: np.ndarray, K: np.ndarray = K, size: tuple[int, int] = (W, H),
           background: float = BACKGROUND) -> tuple[np.ndarray, np.ndarray]:
    """Exact depth (H,W) float32 metres and mask (H,W) bool of the sphere centred at the object origin."""
    w, h = size
    v, u = np.mgrid[0:h, 0:w].astype(float)
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T  # z = 1, so t is the z depth
    c = T_obj_to_cam[:3, 3]
    b = rays @ c
    a = (rays**2).sum(-1)
    disc = b * b - a * (c @ c - RADIUS**2)
    hit = disc > 0
    t = (b - np.sqrt(np.maximum(disc, 0.0))) / a
    return np.where(hit, t, background).astype(np.float32), hit


def new_volume(**kw) -> TSDFVolume:
    return TSDFVolume.around(np.zeros(3), 0.11, VOXEL, TRUNC, **kw)


def fused(views: list[np.ndarray]) -> TSDFVolume:
    vol = new_volume()
    for T in views:
        depth, mask = render(T)
        assert vol.integrate(depth, K, T, mask)
    return vol


@pytest.fixture(scope="module")
def six_view_volume() -> TSDFVolume:
    return fused(SIX_VIEWS)


def sphere_points(n: int, radius: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * radius, d


def test_is_an_object_field(six_view_volume):
    assert isinstance(six_view_volume, ObjectField)
    assert six_view_volume.ready
    assert not new_volume().ready


def test_sdf_matches_true_distance_near_surface(six_view_volume):
    rng = np.random.default_rng(1)
    offset = rng.uniform(-1.5 * VOXEL, 1.5 * VOXEL, 5000)
    p, _ = sphere_points(5000, 1.0)
    p *= (RADIUS + offset)[:, None]
    s = six_view_volume.sdf(p)
    known = np.isfinite(s)
    assert known.mean() > 0.995
    err = np.abs(s[known] - offset[known])
    assert np.median(err) < 0.1 * VOXEL
    assert err.max() < 0.5 * VOXEL


def test_gradient_is_the_normal_and_the_derivative(six_view_volume):
    p, normal = sphere_points(5000, RADIUS, seed=2)
    p += normal * np.random.default_rng(3).uniform(-VOXEL, VOXEL, (5000, 1))
    s, g, known = six_view_volume.sdf_and_gradient(p)
    assert known.all()
    cos = (g * normal).sum(1) / np.linalg.norm(g, axis=1)
    assert np.percentile(cos, 1) > 0.95
    assert cos.min() > 0.85
    assert np.median(np.linalg.norm(g, axis=1)) == pytest.approx(1.0, abs=0.05)
    np.testing.assert_allclose(s, six_view_volume.sdf(p))
    # Central differences of the interpolant agree with the analytic gradient (a step this small rarely
    # crosses a cell face, where the trilinear interpolant's derivative jumps).
    eps = 1e-7
    fd = np.stack([(six_view_volume.sdf(p + eps * e) - six_view_volume.sdf(p - eps * e)) / (2 * eps)
                   for e in np.eye(3)], axis=1)
    close = np.all(np.abs(fd - g) < 1e-4, axis=1)
    assert close.mean() > 0.98


def test_unobserved_and_outside_points_are_unknown():
    vol = fused([SIX_VIEWS[0]])  # the camera looks along the object's +z: the -z hemisphere is seen
    front = np.array([[0.0, 0.0, -RADIUS]])
    back = np.array([[0.0, 0.0, RADIUS], [0.0, 0.0, RADIUS + 0.5 * VOXEL]])
    deep = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -RADIUS + 3 * TRUNC]])  # inside, beyond the truncation
    outside = np.array([[0.2, 0.0, 0.0], [0.0, -0.06, 0.0], [np.nan, 0.0, 0.0]])
    assert np.isfinite(vol.sdf(front)).all()
    for q in (back, deep, outside):
        assert np.isnan(vol.sdf(q)).all()
        s, g, known = vol.sdf_and_gradient(q)
        assert not known.any()
        assert np.all(s == 0.0) and np.all(g == 0.0)


def test_free_space_carving_in_front_of_surfaces():
    vol = fused([SIX_VIEWS[0]])
    # 1.2 cm in front of the sphere on the camera ray: saturated free space. 2 mm in front: inside the band.
    s = vol.sdf(np.array([[0.0, 0.0, -RADIUS - 0.012], [0.0, 0.0, -RADIUS - 0.002]]))
    assert s[0] == pytest.approx(TRUNC, abs=1e-6)
    assert s[1] == pytest.approx(0.002, abs=0.3 * VOXEL)
    # Beside the sphere, in front of the background wall: only the background pixels can say it is free.
    beside = np.array([[0.05, 0.0, 0.0]])
    assert vol.sdf(beside)[0] == pytest.approx(TRUNC, abs=1e-6)
    # Voxels behind the camera plane or projecting outside the image are never touched.
    T = np.eye(4)  # the volume centred on the camera itself
    depth, mask = render(pose(np.eye(3)))
    cam_vol = new_volume()
    cam_vol.integrate(depth, K, T, mask)
    z = cam_vol.voxel_centers()[..., 2]
    assert cam_vol.weight[z <= 0].max() == 0.0
    assert cam_vol.weight[z > 0.01].max() > 0.0


PATCH = (slice(232, 248), slice(392, 404))  # u ~ 398 px: x ~ 5 cm at 0.38 m, clear of the sphere (u <= 380)


def phantom_view() -> tuple[np.ndarray, np.ndarray]:
    """Front view whose object mask wrongly includes a patch beside the sphere at z = 0.38 m (a segmentation
    error): depth (H,W), object mask (H,W)."""
    depth, mask = render(SIX_VIEWS[0])
    patch = np.zeros((H, W), bool)
    patch[PATCH] = True
    assert not (patch & mask).any()
    depth = depth.copy()
    depth[patch] = 0.38
    return depth, mask | patch


def patch_voxels(vol: TSDFVolume) -> np.ndarray:
    """Flat indices of the voxels that project into the patch's pixels in the front view."""
    q = vol.voxel_centers().reshape(-1, 3) @ SIX_VIEWS[0][:3, :3].T + SIX_VIEWS[0][:3, 3]
    uv, _ = project(q, K)
    col, row = np.round(uv[:, 0]), np.round(uv[:, 1])
    return np.flatnonzero((row >= PATCH[0].start) & (row < PATCH[0].stop)
                          & (col >= PATCH[1].start) & (col < PATCH[1].stop))


def test_background_carves_phantom_geometry_but_hand_pixels_do_not():
    depth, mask = phantom_view()
    vol = new_volume()
    vol.integrate(depth, K, SIX_VIEWS[0], mask)
    idx = patch_voxels(vol)
    idx = idx[vol.weight.ravel()[idx] > 0]
    phantom = idx[vol.tsdf.ravel()[idx] < 0.5]
    assert phantom.size > 100
    assert (vol.tsdf.ravel()[phantom] < 0).sum() > 50  # "inside" geometry behind the phantom surface

    # The patch is really background (the wall at 0.7 m) but covered by the hand mask: no change at all.
    true_depth, true_mask = render(SIX_VIEWS[0])
    hand = np.zeros((H, W), bool)
    hand[226:254, 386:410] = True
    before = vol.to_arrays()
    vol.integrate(true_depth, K, SIX_VIEWS[0], true_mask, hand_mask=hand)
    np.testing.assert_array_equal(vol.tsdf.ravel()[idx], before["tsdf"].ravel()[idx])
    np.testing.assert_array_equal(vol.weight.ravel()[idx], before["weight"].ravel()[idx])
    # Hand pixels are not evidence for never-seen voxels either.
    fresh = new_volume()
    fresh.integrate(true_depth, K, SIX_VIEWS[0], true_mask, hand_mask=hand)
    assert np.all(fresh.weight.ravel()[idx] == 0.0)

    # Without the hand the same background pixels carve the phantom away (free space is weighted lightly,
    # so it takes a few views to outvote one bad one).
    t0 = vol.tsdf.ravel()[phantom].copy()
    vol.integrate(true_depth, K, SIX_VIEWS[0], true_mask)
    assert np.all(vol.tsdf.ravel()[phantom] > t0)
    for _ in range(3):
        vol.integrate(true_depth, K, SIX_VIEWS[0], true_mask)
    assert np.all(vol.tsdf.ravel()[phantom] > 0.0)
    assert vol.sdf(np.array([[0.05, 0.0, -0.02]]))[0] > 0.5 * TRUNC  # the phantom surface is gone


def test_mesh_of_six_views_matches_the_sphere(six_view_volume):
    mesh = six_view_volume.extract_mesh()
    assert mesh is not None and len(mesh.faces) > 1000
    v = np.asarray(mesh.vertices)
    radial = np.abs(np.linalg.norm(v, axis=1) - RADIUS)
    truth, normal = sphere_points(20000, RADIUS, seed=4)
    samples = np.concatenate([v, mesh.triangles_center])
    accuracy = np.abs(np.linalg.norm(samples, axis=1) - RADIUS).mean()
    completion = cKDTree(samples).query(truth)[0].mean()
    chamfer = 0.5 * (accuracy + completion)
    assert chamfer < 0.002
    assert radial.max() < VOXEL  # no stray surface (e.g. at the unobserved inside)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * RADIUS**3, rel=0.03)  # positive: outward winding
    vn = mesh.vertex_normals
    assert np.mean((vn * v).sum(1) / np.linalg.norm(v, axis=1) > 0.9) > 0.99


def test_unobserved_space_makes_no_surface():
    mesh = fused([SIX_VIEWS[0]]).extract_mesh()
    assert mesh is not None
    v = np.asarray(mesh.vertices)
    # Only the seen cap: nothing on the hidden side, nothing where the observed band meets unknown space.
    assert np.abs(np.linalg.norm(v, axis=1) - RADIUS).max() < VOXEL
    assert v[:, 2].max() < 0.2 * RADIUS
    assert new_volume().extract_mesh() is None


def test_surface_points_lie_on_the_sphere(six_view_volume):
    p, n = six_view_volume.surface_points(3000)
    assert len(p) == 3000
    r = np.linalg.norm(p, axis=1)
    assert np.abs(r - RADIUS).max() < 0.3 * VOXEL
    assert ((n * p).sum(1) / r).min() > 0.95
    p2, n2 = six_view_volume.surface_points(3000)
    np.testing.assert_array_equal(p, p2)
    np.testing.assert_array_equal(n, n2)
    # Spread over the whole sphere, not one patch.
    assert np.abs(p.mean(axis=0)).max() < 0.1 * RADIUS


def test_crop_with_shifted_intrinsics_fuses_like_the_full_image():
    T = SIX_VIEWS[1]
    rgb = np.zeros((H, W, 3), np.uint8)
    depth, mask = render(T)
    obs = observe(0, rgb, depth, K, mask, None, ObservationConfig(margin_px=24))
    assert obs.depth.shape[0] < H and obs.depth.shape[1] < W
    full, crop = new_volume(), new_volume()
    full.integrate(depth, K, T, mask)
    crop.integrate(obs.depth, obs.K, T, obs.object_mask, obs.hand_mask)
    near = np.abs(np.linalg.norm(crop.voxel_centers(), axis=-1) - RADIUS) < 0.01
    near &= full.weight > 0
    assert near.sum() > 10000
    # Equal up to float32 rounding (the crop's rays are computed from another principal point).
    np.testing.assert_allclose(crop.tsdf[near], full.tsdf[near], atol=1e-4)
    np.testing.assert_allclose(crop.weight[near], full.weight[near], atol=1e-4)
    # The crop knows nothing beyond its borders; the full image carved the whole field of view.
    assert (crop.weight > 0).sum() < (full.weight > 0).sum()


def test_a_hand_running_off_the_crop_makes_no_surface_along_the_crop_border():
    """A hand crossing the sphere runs off the crop's edge. The sphere may go on under the hand past that edge,
    not past the rest of the border: free rays along it carry their full distance, and the fused field's
    surface points all lie on the sphere (with every edge counted as occluder, the crop border's frustum
    became a phantom surface centimetres away)."""
    T = SIX_VIEWS[0]
    rgb = np.zeros((H, W, 3), np.uint8)
    depth, mask = render(T)
    hand = np.zeros((H, W), bool)
    rows = np.flatnonzero(mask.any(axis=1))
    hand[rows[len(rows) // 2] - 8: rows[len(rows) // 2] + 8, :] = True  # a finger band across the whole image
    depth[hand] = DISTANCE - 2 * RADIUS
    obs = observe(0, rgb, depth, K, mask & ~hand, hand, ObservationConfig(margin_px=24))
    assert obs.hand_mask[:, 0].any() and obs.hand_mask[:, -1].any()  # the hand runs off the crop both sides
    vol = TSDFVolume.around(np.zeros(3), 0.2, 2 * VOXEL, TRUNC)  # reaching past the crop's border
    vol.integrate(obs.depth, obs.K, T, obs.object_mask, obs.hand_mask)
    p, _ = vol.surface_points(3000)
    assert len(p) > 100
    assert np.abs(np.linalg.norm(p, axis=1) - RADIUS).max() < 2 * vol.voxel_size  # phantoms were 5-6 cm off
    # Free space by the crop's corners (far from the hand) is known to be far from anything: a full truncation.
    r0, c0 = obs.offset
    h, w = obs.depth.shape
    e = 10  # pixels in from the border: the interpolation needs all 8 voxels round a point observed
    corners = np.array([[c0 + e, r0 + e], [c0 + w - e, r0 + e], [c0 + e, r0 + h - e], [c0 + w - e, r0 + h - e]])
    rays = np.c_[corners, np.ones(4)] @ np.linalg.inv(K).T
    sdf, _, known = vol.sdf_and_gradient(DISTANCE * rays - T[:3, 3])  # T: a pure translation
    assert known.all() and (sdf > 0.9 * TRUNC).all()


def test_weights_are_capped_and_averaged():
    vol = new_volume(max_weight=3.0)
    depth, mask = render(SIX_VIEWS[0])
    for _ in range(5):
        vol.integrate(depth, K, SIX_VIEWS[0], mask, weight=0.5)
    # A frontal object pixel counts fully (incidence ~1), free space a quarter.
    assert 2.45 < vol.weight.max() <= 2.5
    assert vol.weight[vol.voxel_centers()[..., 0] > 0.05].max() == pytest.approx(5 * 0.5 * 0.25)
    vol.integrate(depth, K, SIX_VIEWS[0], mask, weight=2.0)
    assert vol.weight.max() == pytest.approx(3.0)
    assert vol.n_integrated == 6
    # Evidence of only free space: fused, but no surface to track against.
    bg_only = new_volume()
    assert bg_only.integrate(depth, K, SIX_VIEWS[0], np.zeros((H, W), bool))
    assert bg_only.n_integrated == 1 and not bg_only.ready
    # Nothing valid at all: no update.
    assert not new_volume().integrate(np.zeros((H, W), np.float32), K, SIX_VIEWS[0], mask)


def test_around_caps_dims_and_keeps_extent():
    center = np.array([0.1, -0.2, 0.3])
    vol = TSDFVolume.around(center, 0.3, 0.001, 0.004, max_dims=64)
    assert vol.dims == (64, 64, 64)
    assert vol.voxel_size == pytest.approx(0.3 / 64)
    assert vol.truncation == pytest.approx(0.004 * 0.3 / 0.064)
    np.testing.assert_allclose(vol.origin + 0.5 * (np.array(vol.dims) - 1) * vol.voxel_size, center)
    assert vol.nbytes == 64**3 * 8
    small = TSDFVolume.around(center, 0.1, 0.002, 0.006)
    assert small.dims == (50, 50, 50) and small.voxel_size == 0.002 and small.truncation == 0.006
    with pytest.raises(ValueError):
        TSDFVolume(np.zeros(3), 0.01, (10, 10, 10), 0.005)  # truncation below one voxel


def test_arrays_round_trip(six_view_volume):
    buf = io.BytesIO()
    np.savez(buf, **six_view_volume.to_arrays())
    buf.seek(0)
    with np.load(buf) as d:
        back = TSDFVolume.from_arrays(d)
    a, b = six_view_volume.to_arrays(), back.to_arrays()
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert back.dims == six_view_volume.dims and back.ready
    p, _ = sphere_points(500, RADIUS, seed=5)
    np.testing.assert_array_equal(back.sdf(p), six_view_volume.sdf(p))
