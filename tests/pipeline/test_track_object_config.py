"""The tracker's config section: strict (every key, right types, no unknown keys), defaults only in conf/."""

import pytest

from egoaero.config import ConfigError, compose
from egoaero.pipeline.track_object import tracker_config


def test_conf_composes_into_a_tracker_config():
    cfg = tracker_config(compose())
    assert cfg.method == "memory_pool" and cfg.memory_pool.top_k == 8
    assert cfg.pose_graph.weights.mask > 0 and cfg.coarse.features in ("sift", "orb")
    assert tracker_config(compose(["tracker.method=icp"])).method == "icp"


def test_bad_values_name_the_key():
    params = compose()
    params["tracker"]["method"] = "magic"
    with pytest.raises(ConfigError, match="tracker.method must be one of memory_pool"):
        tracker_config(params)
    params = compose()
    params["tracker"]["memory_pool"]["top_kk"] = 3
    with pytest.raises(ConfigError, match=r"unknown key tracker.memory_pool.top_kk \(did you mean 'top_k'\?\)"):
        tracker_config(params)
    params = compose()
    params["tracker"]["coarse"]["ransac_iterations"] = "many"
    with pytest.raises(ConfigError, match="tracker.coarse.ransac_iterations must be int"):
        tracker_config(params)
    params = compose()
    del params["tracker"]["gates"]["jump_deg"]
    with pytest.raises(ConfigError, match="tracker.gates.jump_deg is missing"):
        tracker_config(params)
    params = compose()
    params["tracker"]["pose_graph"]["weights"]["geo"] = 2  # ints are fine for floats
    assert tracker_config(params).pose_graph.weights.geo == 2.0
    # Lists of numbers become tuples of floats; anything else names the key.
    assert tracker_config(compose(["tracker.gates.reloc_turns_deg=[30,60]"])).gates.reloc_turns_deg == (30.0, 60.0)
    params = compose()
    params["tracker"]["gates"]["reloc_turns_deg"] = [30, "x"]
    with pytest.raises(ConfigError, match="tracker.gates.reloc_turns_deg must be a list of numbers"):
        tracker_config(params)


def test_the_palm_prior_comes_from_the_hand_stage_corrected_joints(tmp_path):
    """Stage hand's depth-corrected joints drive the prior; frames it only interpolated are no evidence; a
    missing or mis-shaped output names the file and what to do."""
    from types import SimpleNamespace

    import numpy as np

    from egoaero.io import RunLayout, SequenceError
    from egoaero.pipeline import outputs
    from egoaero.pipeline.stage import StageContext
    from egoaero.pipeline.track_object import _hand_prior

    T = 6
    seq = SimpleNamespace(num_frames=T)  # all _hand_prior asks of the sequence
    run = tmp_path / "run"
    ctx = StageContext(sequence=tmp_path, run=RunLayout(run), params=compose())
    cfg = tracker_config(ctx.params)
    with pytest.raises(SequenceError, match="hand/joints.npy.*needs the hand stage's output.*hand_prior.enabled=false"):
        _hand_prior(ctx, seq, cfg)
    (run / "hand").mkdir(parents=True)
    joints = np.random.default_rng(0).normal(size=(T, 21, 3))
    interpolated = np.zeros(T, bool)
    interpolated[2] = True
    np.save(run / outputs.HAND_JOINTS_AFTER, joints)
    np.save(run / outputs.HAND_VALID, np.ones(T, bool))
    np.save(run / outputs.HAND_INTERPOLATED, interpolated)
    prior = _hand_prior(ctx, seq, cfg)
    assert prior is not None and [prior.has(t) for t in range(T)] == [t != 2 for t in range(T)]
    unsmoothed = _hand_prior(ctx, seq, tracker_config(compose(["tracker.hand_prior.smooth_frames=0"])))
    assert unsmoothed is not None
    np.testing.assert_array_equal(unsmoothed.palm, joints[:, [0, 5, 9, 13, 17]])
    np.save(run / outputs.HAND_VALID, np.ones(T - 1, bool))
    with pytest.raises(SequenceError, match="hand/joints.npy.*rerun stage hand"):
        _hand_prior(ctx, seq, cfg)
    assert _hand_prior(ctx, seq, tracker_config(compose(["tracker.hand_prior.enabled=false"]))) is None


def test_thehand_surface_comes_from_the_hand_stage_mesh(tmp_path):
    """Stage hand's corrected vertices, at the frames it found the hand (not interpolated); a missing or
    mis-shaped file names itself and the option that does without it."""
    from types import SimpleNamespace

    import numpy as np

    from egoaero.io import RunLayout, SequenceError
    from egoaero.pipeline import outputs
    from egoaero.pipeline.stage import StageContext
    from egoaero.pipeline.track_object import hand_surface

    T = 4
    seq = SimpleNamespace(num_frames=T)
    run = tmp_path / "run"
    ctx = StageContext(sequence=tmp_path, run=RunLayout(run), params=compose())
    cfg = tracker_config(ctx.params)
    (run / "hand").mkdir(parents=True)
    np.save(run / outputs.HAND_JOINTS_AFTER, np.zeros((T, 21, 3)))
    np.save(run / outputs.HAND_VALID, np.array([True, True, False, True]))
    np.save(run / outputs.HAND_INTERPOLATED, np.array([False, False, False, True]))
    with pytest.raises(SequenceError, match="hand/vertices.npy.*hand_surface_mm=0"):
        hand_surface(ctx, seq, cfg)
    vertices = np.random.default_rng(0).normal(size=(T, 30, 3)).astype(np.float32)
    np.save(run / outputs.HAND_VERTICES, vertices)
    surface = hand_surface(ctx, seq, cfg)
    assert surface is not None and [surface.at(t) is not None for t in range(T)] == [True, True, False, False]
    np.testing.assert_allclose(surface.at(1), vertices[1])
    np.save(run / outputs.HAND_VERTICES, vertices[:, :, :2])
    with pytest.raises(SequenceError, match=r"hand/vertices.npy.*expected \(4, V, 3\).*rerun stage hand"):
        hand_surface(ctx, seq, cfg)
    assert hand_surface(ctx, seq, tracker_config(compose(["tracker.observation.hand_surface_mm=0"]))) is None
