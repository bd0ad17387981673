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
