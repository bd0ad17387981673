"""The object region of a frame (egoaero.object.observation): the visible surface, measured independently of
distance."""

from __future__ import annotations

import numpy as np
from conftest import K_DEFAULT

from egoaero.object.observation import ObservationConfig, observe

H, W = 240, 320


def plane_frame(depth_m: float, rows: slice, cols: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fronto-parallel plane at `depth_m` filling the image; the object mask is the (rows, cols) rectangle."""
    depth = np.full((H, W), depth_m, np.float32)
    mask = np.zeros((H, W), bool)
    mask[rows, cols] = True
    rgb = np.full((H, W, 3), 128, np.uint8)
    return rgb, depth, mask


def test_visible_surface_does_not_depend_on_distance():
    """The same 8 x 6 cm patch at 0.5 m and at 1 m: four times fewer pixels, the same surface in m²."""
    cfg = ObservationConfig()
    fx, fy = K_DEFAULT[0, 0], K_DEFAULT[1, 1]
    patches = []
    for z in (0.5, 1.0):
        w, h = int(round(0.08 * fx / z)), int(round(0.06 * fy / z))
        rgb, depth, mask = plane_frame(z, slice(100, 100 + h), slice(100, 100 + w))
        patches.append(observe(0, rgb, depth, K_DEFAULT, mask, None, cfg))
    near, far = patches
    assert near.area > 3.5 * far.area
    assert abs(near.surface_area - 0.08 * 0.06) < 0.0002 and abs(far.surface_area - 0.08 * 0.06) < 0.0004


def test_slivers_between_fingers_are_kept():
    """An object seen through four 5 px gaps between fingers: the hand band (3 px) and the erosion (2 px) leave
    nothing of it, the loose cut keeps the gaps and never a hand pixel; a plain view keeps its strict cut."""
    cfg = ObservationConfig()
    rgb, depth, mask = plane_frame(0.6, slice(80, 140), slice(100, 160))
    hand = np.zeros((H, W), bool)
    for c in range(100, 160, 15):
        hand[70:150, c:c + 10] = True  # fingers 10 px wide, 5 px apart, across the object
    strict = ObservationConfig(sliver_points=0)
    assert observe(0, rgb, depth, K_DEFAULT, mask, hand, strict).valid.sum() < cfg.sliver_points
    obs = observe(0, rgb, depth, K_DEFAULT, mask, hand, cfg)
    r0, c0 = obs.offset
    rows, cols = np.nonzero(obs.valid)
    assert len(rows) >= cfg.sliver_points
    assert not hand[rows + r0, cols + c0].any()
    plain = observe(0, rgb, depth, K_DEFAULT, mask, None, cfg)
    assert plain.valid.sum() == observe(0, rgb, depth, K_DEFAULT, mask, None, strict).valid.sum() < mask.sum()


def test_points_on_the_hand_bled_into_the_object_mask_are_not_object_points():
    """A held object mostly hidden by the hand: the ragged object mask covers a band of the hand in front of it
    (1 cm nearer the camera, within the depth filter), and the hand mask misses that band. With the hand's mesh
    (vertices 4 mm apart on the hand's surface) no point of the band is an object point; the object's own stay.
    The mask is left as given (its area is what the visibility checks compare)."""
    from egoaero.geometry.camera import backproject
    from egoaero.object.observation import HandSurface

    cfg = ObservationConfig()
    rgb, depth, mask = plane_frame(0.6, slice(80, 140), slice(100, 160))
    depth[80:140, 130:170] = 0.59  # the hand, in front of the object's right half ...
    hand_mask = np.zeros((H, W), bool)
    hand_mask[80:140, 146:170] = True  # ... of which the given mask misses a 16 px band
    band = np.zeros((H, W), bool)
    band[80:140, 130:146] = True
    grid = (np.arange(H)[:, None] % 4 == 0) & (np.arange(W)[None] % 4 == 0)
    vertices, _ = backproject(depth, K_DEFAULT, (depth < 0.595) & grid)
    plain = observe(0, rgb, depth, K_DEFAULT, mask, hand_mask, cfg)
    surface = HandSurface(vertices[None], np.array([True]))
    obs = observe(0, rgb, depth, K_DEFAULT, mask, hand_mask, cfg, surface.at(0))
    r0, c0 = obs.offset
    rows, cols = np.nonzero(obs.valid)
    assert not band[rows + r0, cols + c0].any()
    assert obs.valid.sum() > 0.9 * observe(0, rgb, depth, K_DEFAULT, mask & ~band, hand_mask, cfg).valid.sum()
    assert obs.area == plain.area
    r0, c0 = plain.offset
    rows, cols = np.nonzero(plain.valid)
    assert band[rows + r0, cols + c0].sum() > 200  # without the mesh, the band counts as object
    assert surface.at(1) is None and HandSurface(vertices[None], np.array([False])).at(0) is None


def test_the_scene_view_tells_a_model_seen_through_from_one_hidden_behind_an_occluder():
    """A table at 0.6 m, the object's mask a patch of it, a hand beside it and, unmasked, something nearer the
    camera (at 0.3 m). Model points at 0.5 m over the table are seen through; over the masks (and their margin)
    or behind the nearer surface they are no evidence either way; points outside the image do not count."""
    cfg = ObservationConfig()
    rgb, depth, mask = plane_frame(0.6, slice(100, 140), slice(100, 140))
    hand = np.zeros((H, W), bool)
    hand[100:140, 60:90] = True
    depth[20:60, 240:300] = 0.3  # an unmasked occluder
    obs = observe(0, rgb, depth, K_DEFAULT, mask, hand, cfg)
    scene = obs.scene
    assert scene is not None and scene.depth.shape == (H // cfg.scene_stride, W // cfg.scene_stride)
    fx, cx, cy = K_DEFAULT[0, 0], K_DEFAULT[0, 2], K_DEFAULT[1, 2]

    def at(pixels: list[tuple[int, int]], z: float = 0.5) -> np.ndarray:
        """Camera-frame points at depth z projecting to the (u, v) pixels."""
        return np.array([[(u - cx) * z / fx, (v - cy) * z / fx, z] for u, v in pixels])

    table, on_object, on_hand, behind = at([(200, 200)]), at([(120, 120)]), at([(75, 120)]), at([(270, 40)])
    margin = at([(120 + cfg.scene_margin_px // 2, 120)])
    assert scene.seen_through(table, 0.01) == 1.0
    for points in (on_object, on_hand, behind, margin):
        assert scene.seen_through(points, 0.01) == 0.0
    # At the table's own depth too: the camera sees a surface there, and the masks say it is not the object.
    assert scene.seen_through(at([(200, 200)], z=0.595), 0.01) == 1.0
    assert scene.seen_through(at([(200, 200)], z=0.65), 0.01) == 0.0  # behind the table: hidden by it
    outside = at([(W + 50, 100)])
    assert scene.seen_through(np.vstack([table, on_object, outside]), 0.01) == 0.5
    assert observe(0, rgb, depth, K_DEFAULT, np.zeros((H, W), bool), hand, cfg).scene is None


def test_the_bled_pixels_are_those_on_the_hand():
    """`bled`: the mask's pixels on the hand's surface (its mesh); reconstruct_object's views make them
    occluders. None of the body's pixels, nor those of a deep object's far end (the depth filter's business)."""
    from egoaero.geometry.camera import backproject

    cfg = ObservationConfig()
    rgb, depth, mask = plane_frame(0.6, slice(80, 140), slice(100, 160))
    depth[80:140, 130:146] = 0.59  # a hand band in front of the object, inside the mask, missed by the hand mask
    depth[80:140, 100:106] = 0.75  # the object's far end, beyond the depth filter
    grid = (np.arange(H)[:, None] % 4 == 0) & (np.arange(W)[None] % 4 == 0)
    vertices, _ = backproject(depth, K_DEFAULT, (depth < 0.595) & grid)
    obs = observe(0, rgb, depth, K_DEFAULT, mask, None, cfg, vertices)
    r0, c0 = obs.offset
    bled = np.zeros((H, W), bool)
    bled[r0:r0 + obs.bled.shape[0], c0:c0 + obs.bled.shape[1]] = obs.bled
    band = np.zeros((H, W), bool)
    band[80:140, 130:146] = True
    assert not (bled & ~band).any()
    assert bled.sum() > 0.8 * band.sum()  # mesh vertices 4 px apart
    assert observe(0, rgb, depth, K_DEFAULT, mask, None, cfg).bled.sum() == 0  # no mesh: no evidence
