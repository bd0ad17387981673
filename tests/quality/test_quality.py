"""The quality stage on small generated data: a box and the open hand posed with its pads on the box's top."""

import json

import numpy as np
import pytest
import trimesh
import yaml

from egoaero.config import CONF_DIR, ConfigError, build, build_section
from egoaero.contact.gaps import pad_vertex_sets
from egoaero.demo.assemble import FORMAT, Demo
from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.model import OpenHand
from egoaero.io import RunLayout
from egoaero.io.demo import write_demo
from egoaero.object.result import TrackStatus
from egoaero.pipeline import outputs
from egoaero.pipeline.quality import QUALITY
from egoaero.pipeline.stage import StageContext
from egoaero.quality.config import QualityConfig
from egoaero.quality.projection import bounded_projection
from egoaero.quality.score import ContactState, assess
from egoaero.quality.tracking import TrackEvidence

T = 24
BOX = trimesh.creation.box(extents=(0.06, 0.06, 0.06))


@pytest.fixture(scope="module")
def hand():
    return OpenHand()


@pytest.fixture(scope="module")
def surface():
    return SurfaceSamples.from_mesh(BOX, 4000, np.random.default_rng(0))


def _cfg(**score) -> QualityConfig:
    raw = yaml.safe_load((CONF_DIR / "quality" / "default.yaml").read_text())
    raw["surface_samples"] = 4000
    raw["projection"]["iterations"] = 8
    raw["score"].update(score)
    return build(QualityConfig, raw, "quality")


def _demo(hand: OpenHand, offset: float = 0.0, rotvecs: np.ndarray | None = None, far: float = 0.0) -> Demo:
    """The object slides along x over frames 6..17; the open hand rests palm-down so the pads sit at the box top
    (pads median gap ~0 before `offset` metres lifts the hand)."""
    rv = np.zeros((T, 16, 3)) if rotvecs is None else rotvecs
    pose = np.tile(np.eye(4), (T, 1, 1))
    state = hand.forward(pose[0], rv[0])
    pads = pad_vertex_sets(np.asarray(hand.regions.label))
    every = np.concatenate(pads)
    z0 = np.median(state.vertices[every, 2])
    x = np.clip((np.arange(T) - 6) / 11, 0, 1) * 0.10
    obj = np.tile(np.eye(4), (T, 1, 1))
    obj[:, 0, 3] = x
    # pads (their median height) on the top face z = 0.03 of the box, the hand over the box centre
    centre = state.vertices[every].mean(axis=0)
    pose[:, :3, 3] = np.stack([x - centre[0], np.full(T, -centre[1]), np.full(T, 0.03 - z0 + offset)], 1)
    pose[:, 0, 3] += far
    st = hand.forward(pose, rv)
    header = {"format": FORMAT, "frames": T, "fps": 30.0, "units": "metres", "hand": "right",
              "hand_model": "open_hand", "object_mesh": outputs.OBJECT_MESH}
    return Demo(hand_vertices=st.vertices.astype(np.float32), hand_joints=st.joints, hand_valid=np.ones(T, bool),
                hand_interpolated=np.zeros(T, bool), hand_faces=hand.faces, hand_label=np.asarray(hand.regions.label),
                hand_finger=np.asarray(hand.regions.finger),
                hand_chain_weight=np.asarray(hand.regions.chain_weight), object_poses=obj,
                object_valid=np.ones(T, bool), camera_poses=np.tile(np.eye(4), (T, 1, 1)), table_from_world=np.eye(4),
                header=header)


def _clean() -> TrackEvidence:
    return TrackEvidence(np.full(T, int(TrackStatus.TRACKED), np.int8), np.full(T, 1.0), np.full(T, 0.9))


def test_good_demo_is_accepted_and_each_term_is_small(hand, surface):
    a = assess(_demo(hand), surface, np.zeros(3), _clean(), _cfg())
    assert a.window[6:18].all() and not a.window[0]
    # the rest-pose thumb does not reach the box top (a residual gap); the score is still the best of the set
    assert a.decision in ("accept", "repairable")
    assert a.score > assess(_demo(hand, offset=0.012), surface, np.zeros(3), _clean(), _cfg()).score
    assert a.terms["U_unresolved"] == 0.0
    assert a.terms["B_repair"] < 0.25
    assert (a.state[a.window][:, 1:4] == ContactState.CONTACT).mean() > 0.8


def test_floating_hand_is_repaired_within_the_bound(hand, surface):
    cfg = _cfg()
    demo = _demo(hand, offset=0.012)
    a = assess(demo, surface, np.zeros(3), _clean(), cfg)
    W = a.window
    assert np.nanmedian(a.gaps_before[W][:, a.candidates]) > 0.009
    assert np.nanmedian(a.gaps_after[W][:, a.candidates]) < cfg.recoverability.eps_gap
    assert a.projection.norms.max() <= cfg.projection.delta_max + 1e-9
    assert 0.3 < a.terms["B_repair"] < 0.7
    assert a.decision in ("repairable", "recapture")
    assert a.attribution[0] in ("repair_budget", "residual_gap")
    assert assess(_demo(hand, offset=0.012), surface, np.zeros(3), _clean(), _cfg(repair_score=0.2)).decision \
        == "repairable"
    recovered = np.isin(a.state[W][:, a.candidates], [ContactState.REPAIRED, ContactState.CONTACT])
    assert recovered.mean() > 0.5 and (a.state[W][:, a.candidates] == ContactState.REPAIRED).any()


def test_the_bound_holds_and_the_object_and_palm_do_not_move(hand, surface):
    cfg = _cfg()
    demo = _demo(hand, offset=0.05)
    pads = pad_vertex_sets(demo.hand_label)
    proj = bounded_projection(demo.hand_vertices, demo.hand_valid, demo.hand_finger, demo.hand_chain_weight, pads,
                              demo.object_poses, demo.object_valid, np.ones(T, bool), np.ones(5, bool), surface,
                              cfg.projection, cfg.contact_fraction)
    assert np.allclose(proj.norms.max(), cfg.projection.delta_max)
    palm = demo.hand_finger < 0
    assert np.array_equal(proj.vertices[:, palm], demo.hand_vertices[:, palm])


def test_hand_far_from_moving_object_is_recaptured(hand, surface):
    a = assess(_demo(hand, far=0.3), surface, np.zeros(3), _clean(), _cfg())  # beyond every pad's reach
    assert a.decision == "recapture"
    assert a.terms["u_motion"] == 1.0
    assert "object_motion_without_contact" in a.attribution[:2]


def test_tracking_failure_is_unresolved(hand, surface):
    demo = _demo(hand)
    status = np.full(T, int(TrackStatus.TRACKED), np.int8)
    status[8:14] = int(TrackStatus.LOST)
    demo.object_valid[8:14] = False
    demo.object_poses[8:14] = np.nan
    residual = np.full(T, 1.0)
    residual[14:17] = 12.0
    a = assess(demo, surface, np.zeros(3), TrackEvidence(status, residual, np.full(T, 0.9)), _cfg())
    assert a.track_failure[8:17].all() and not a.track_failure[:8].any()
    assert a.terms["u_track"] == pytest.approx(9 / T)
    assert a.decision == "recapture" and a.attribution[0] == "object_tracking"


def test_pose_jump_is_a_tracking_failure_without_a_report(hand, surface):
    demo = _demo(hand)
    demo.object_poses[3, :3, 3] += 0.2
    a = assess(demo, surface, np.zeros(3), TrackEvidence(), _cfg())
    assert a.track_causes["pose_jump"][2:5].all()
    assert any("no tracker" in n for n in a.notes)


def test_implausible_articulation_is_unresolved(hand, surface):
    rv = np.zeros((T, 16, 3))
    for bone in (2, 5, 11):  # index, middle, ring PIP bent backwards 70 degrees
        rv[:, bone, 1] = -np.deg2rad(70)
    a = assess(_demo(hand, rotvecs=rv), surface, np.zeros(3), _clean(), _cfg())
    assert a.terms["u_articulation"] == 1.0
    assert a.articulation_causes["hyperextension"].all()
    assert a.decision == "recapture" and "hand_articulation" in a.attribution


def test_score_is_the_exponential_of_the_weighted_terms(hand, surface):
    cfg = _cfg(alpha=0.7, beta=1.3, gamma=4.0)
    a = assess(_demo(hand, offset=0.008), surface, np.zeros(3), _clean(), cfg)
    t = a.terms
    assert a.score == pytest.approx(np.exp(-0.7 * t["R_after"] - 1.3 * t["B_repair"] - 4.0 * t["U_unresolved"]))
    assert t["U_unresolved"] == pytest.approx(t["u_track"] + t["u_articulation"] + t["u_motion"])
    norms = a.projection.norms[a.window & a.projection.projected][:, a.candidates]
    assert t["B_repair"] == pytest.approx(np.median(norms) / cfg.projection.delta_max)


def test_stage_writes_the_report_deterministically(tmp_path, hand):
    run = tmp_path / "run"
    demo = _demo(hand, offset=0.006)
    write_demo(run / outputs.DEMO, run / outputs.DEMO_HEADER, demo)
    (run / outputs.OBJECT_MESH).parent.mkdir(parents=True)
    (run / outputs.OBJECT_STATUS).parent.mkdir(parents=True)
    BOX.export(run / outputs.OBJECT_MESH)
    np.save(run / outputs.OBJECT_STATUS, np.full(T, int(TrackStatus.TRACKED), np.int8))
    np.savez(run / outputs.OBJECT_TRACK_REPORT, residual_mm=np.ones(T), inlier_ratio=np.full(T, 0.9))
    raw = yaml.safe_load((CONF_DIR / "quality" / "default.yaml").read_text())
    raw.update(surface_samples=4000)
    raw["projection"]["iterations"] = 6
    params = {"quality": raw}
    ctx = StageContext(sequence=tmp_path, run=RunLayout(run), params=params)
    record = QUALITY(ctx)
    first = json.loads((run / outputs.QUALITY_REPORT).read_text())
    for rel in (outputs.QUALITY_GAPS_PLOT, outputs.QUALITY_CORRECTIONS_PLOT, outputs.QUALITY_SUMMARY_PLOT):
        assert (run / rel).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(run / outputs.QUALITY_DIAGNOSTICS) as npz:
        assert npz["gaps_before"].shape == (T, 5) and npz["correction"].shape == (T, 5, 3)
    assert first["decision"] in ("accept", "repairable", "recapture") and record["decision"] == first["decision"]
    assert set(first["per_finger"]) == {"thumb", "index", "middle", "ring", "little"}
    from egoaero.metrics.quality import quality_metrics
    assert quality_metrics(first)["score"] == first["score"]
    raw["plots"] = False
    QUALITY(ctx)
    assert json.loads((run / outputs.QUALITY_REPORT).read_text())["score"] == first["score"]


def test_a_demo_without_an_object_mesh_is_recaptured_not_crashed(tmp_path, hand):
    run = tmp_path / "run"
    write_demo(run / outputs.DEMO, run / outputs.DEMO_HEADER, _demo(hand))  # names reconstruct_object/object.obj
    raw = yaml.safe_load((CONF_DIR / "quality" / "default.yaml").read_text())
    record = QUALITY(StageContext(sequence=tmp_path, run=RunLayout(run), params={"quality": raw}))
    report = json.loads((run / outputs.QUALITY_REPORT).read_text())
    assert record["decision"] == report["decision"] == "recapture"
    assert report["primary_failure"] == "object_reconstruction"
    from egoaero.metrics.quality import quality_metrics
    assert quality_metrics(report) == {"decision": "recapture", "score": 0.0}


def test_bad_config_is_one_clear_error():
    raw = yaml.safe_load((CONF_DIR / "quality" / "default.yaml").read_text())
    raw["score"]["accept_score"] = 0.1  # below repair_score
    with pytest.raises(ConfigError, match="repair_score"):
        build_section(QualityConfig, {"quality": raw}, "quality")
    raw = yaml.safe_load((CONF_DIR / "quality" / "default.yaml").read_text())
    raw["projection"]["delta_maxx"] = 0.01
    with pytest.raises(ConfigError, match="did you mean 'delta_max'"):
        build_section(QualityConfig, {"quality": raw}, "quality")
    with pytest.raises(ConfigError, match="section 'quality'"):
        build_section(QualityConfig, {}, "quality")
