"""tracker.method=icp_open3d: refused at start without Open3D; with it, it tracks the rendered box + cylinder."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import box_and_cylinder_mesh, motion_poses, render_observation
from test_icp import pose_errors

from egoaero.config import ConfigError
from egoaero.object.icp import IcpConfig
from egoaero.object.result import TrackStatus
from egoaero.object.tracker import TrackerConfig, make_tracker


def test_without_open3d_the_method_is_refused_at_start_naming_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "open3d", None)  # import open3d raises ImportError
    with pytest.raises(ConfigError, match=r"pip install open3d==0\.20\.0"):
        make_tracker(TrackerConfig(method="icp_open3d"))


def test_tracks_thirty_frames_within_two_degrees_and_three_millimetres():
    pytest.importorskip("open3d")
    from egoaero.object.icp_open3d import Open3dIcpTracker

    poses = motion_poses(30)
    mesh = box_and_cylinder_mesh()
    tracker = Open3dIcpTracker(IcpConfig())
    results = [tracker.track(render_observation(T, i, mesh=mesh)) for i, T in enumerate(poses)]
    assert results[0].status == TrackStatus.INITIALIZED
    assert all(r.status == TrackStatus.TRACKED for r in results[1:])
    for t, r in enumerate(results):
        rot, trans = pose_errors(r.pose, poses[t], results[0].pose, poses[0])
        assert rot < 2.0 and trans < 3.0, f"frame {t}: {rot:.2f} deg, {trans:.2f} mm"
    assert np.isfinite(results[-1].residual_mm)
