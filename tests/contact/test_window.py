import pytest
import numpy as np

from egoaero.contact.config import WindowConfig
from egoaero.contact.window import active_window, boundary_taper, smooth_on_segments, triangular_kernel
from egoaero.timeline import dilate, runs


def test_segments_and_dilate():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 0], bool)
    assert runs(m) == [(1, 3), (5, 6)]
    assert dilate(m, 1).tolist() == [1, 1, 1, 1, 1, 1, 1, 0]
    assert runs(np.zeros(3, bool)) == []


def test_active_window_needs_validity_distance_ranges_and_the_padded_prior():
    T = 20
    valid = np.ones(T, bool)
    valid[3] = False
    dist = np.full(T, 0.01)
    dist[15:] = 0.2  # far: no manipulation
    dist[5] = np.nan
    w = active_window(valid, np.ones(T, bool), dist, WindowConfig(max_distance=0.04, stage_padding=2))
    assert w.tolist() == [True] * 3 + [False, True, False] + [True] * 9 + [False] * 5
    prior = np.zeros(T, bool)
    prior[8:10] = True
    w = active_window(valid, np.ones(T, bool), dist, WindowConfig(max_distance=0.04, stage_padding=2), prior)
    assert np.flatnonzero(w).tolist() == [6, 7, 8, 9, 10, 11]
    w = active_window(valid, np.ones(T, bool), dist, WindowConfig(frame_ranges=(0, 2, 10, 12)))
    assert np.flatnonzero(w).tolist() == [0, 1, 10, 11]


def test_boundary_taper_ramps_six_frames_at_each_end():
    active = np.zeros(30, bool)
    active[2:22] = True
    b = boundary_taper(active, 6)
    np.testing.assert_allclose(b[2:8], np.arange(1, 7) / 7)
    np.testing.assert_allclose(b[8:16], 1.0)
    np.testing.assert_allclose(b[16:22], np.arange(6, 0, -1) / 7)
    assert b[:2].sum() == 0 and b[22:].sum() == 0


def test_triangular_kernel_and_smoothing():
    k = triangular_kernel(9)
    np.testing.assert_allclose(k, np.array([1, 2, 3, 4, 5, 4, 3, 2, 1]) / 25)
    active = np.zeros(40, bool)
    active[5:35] = True
    taper = boundary_taper(active, 6)
    x = np.zeros((40, 3))
    x[active] = [0.01, -0.02, 0.0]
    y = smooth_on_segments(x, active, 9, taper)
    # a constant correction stays constant (renormalised at the segment ends), times the taper
    np.testing.assert_allclose(y, x * taper[:, None], atol=1e-15)
    spike = np.zeros((40, 3))
    spike[20, 0] = 1.0
    y = smooth_on_segments(spike, active, 9, np.ones(40))
    np.testing.assert_allclose(y[16:25, 0], k, atol=1e-12)
    assert y[:5].sum() == 0 and y[35:].sum() == 0
    # present entries only: a correction present every other frame is not halved
    present = np.zeros(40, bool)
    present[5:35:2] = True
    z = np.where(present[:, None], 0.01, 0.0)
    y = smooth_on_segments(z, active, 9, np.ones(40), present)
    np.testing.assert_allclose(y[active], 0.01)


def test_hold_nearest_fills_invalid_frames_from_the_nearest_valid_one():
    from egoaero.timeline import hold_nearest

    x = np.arange(8.0)
    valid = np.array([0, 1, 0, 0, 0, 1, 0, 0], bool)
    assert hold_nearest(x, valid).tolist() == [1, 1, 1, 1, 5, 5, 5, 5]  # a tie (frame 3) takes the earlier
    with pytest.raises(ValueError):
        hold_nearest(x, np.zeros(8, bool))
