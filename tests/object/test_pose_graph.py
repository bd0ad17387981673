"""The local pose graph: each term's analytic Jacobian against central differences of its residual under the
left perturbation exp(δ^) T, and Gauss-Newton on rendered views with known poses (E_geo, E_sdf, E_pose)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import box_and_cylinder_mesh, motion_poses, render_observation
from scipy.ndimage import map_coordinates

from egoaero.geometry import se3, so3
from egoaero.object.field import FieldSample
from egoaero.object.observation import ObjectObservation
from egoaero.object.pose_graph import FeatureEdge, GraphNode, PoseGraph, PoseGraphConfig, TermWeights, _Atlas
from egoaero.object.tsdf import TSDFVolume

H_STEP = 1e-6
# l2: every IRLS weight is exactly 1, so the rows are the plain residual and Jacobian divided by the term's scale.
L2 = PoseGraphConfig(kernel="l2")


def dense_jacobian(rows, n_nodes: int) -> np.ndarray:
    """(M, 6N) Jacobian of a term's stacked rows (Ja on node a, plus Jb on node b for pair terms)."""
    J = np.zeros((rows.r.size, 6 * n_nodes))
    m = np.arange(rows.r.size)
    for d in range(6):
        np.add.at(J, (m, 6 * rows.a + d), rows.Ja[:, d])
        if rows.b is not None:
            np.add.at(J, (m, 6 * rows.b + d), rows.Jb[:, d])
    return J


def numeric_jacobian(residual, poses: np.ndarray) -> np.ndarray:
    """(M, 6N) central differences of residual(poses) (M,) for T_k <- exp(δ^) T_k, node by node."""
    cols = []
    for k in range(poses.shape[0]):
        for e in np.eye(6):
            plus, minus = poses.copy(), poses.copy()
            plus[k] = se3.exp(H_STEP * e) @ poses[k]
            minus[k] = se3.exp(-H_STEP * e) @ poses[k]
            cols.append((residual(plus) - residual(minus)) / (2 * H_STEP))
    return np.stack(cols, axis=1)


def right_perturbed(T: np.ndarray, deg: float, mm: float, seed: int) -> np.ndarray:
    """T moved by `deg` about an axis through the object origin and `mm` along a direction (object frame)."""
    rng = np.random.default_rng(seed)
    axis, step = rng.normal(size=3), rng.normal(size=3)
    xi = np.r_[step / np.linalg.norm(step) * mm * 1e-3, axis / np.linalg.norm(axis) * np.radians(deg)]
    return T @ se3.exp(xi)


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    return (float(np.degrees(so3.geodesic_distance(T_est[:3, :3], T_true[:3, :3]))),
            float(1e3 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])))


class EllipsoidField:
    """Analytic field 0.02 (|A (x - c)| - 1), metres, of a rotated ellipsoid (semi-axes 5, 3, 2 cm), known within
    6 cm of its centre. Anisotropic on purpose: a transposed rotation in the Jacobian gives other numbers here."""

    ready = True

    def __init__(self) -> None:
        self.A = np.diag([1 / 0.05, 1 / 0.03, 1 / 0.02]) @ so3.exp(np.array([0.3, -0.2, 0.5]))
        self.c = np.array([0.005, -0.004, 0.002])

    def sdf_and_gradient(self, x: np.ndarray) -> FieldSample:
        y = (x - self.c) @ self.A.T
        norm = np.linalg.norm(y, axis=1)
        known = np.linalg.norm(x - self.c, axis=1) < 0.06
        value = np.where(known, 0.02 * (norm - 1.0), 0.0)
        grad = np.where(known[:, None], 0.02 * (y / norm[:, None]) @ self.A, 0.0)
        return FieldSample(value, grad, known)

    def sdf(self, x: np.ndarray) -> np.ndarray:
        s, _, known = self.sdf_and_gradient(x)
        return np.where(known, s, np.nan)


@pytest.fixture(scope="module")
def rendered():
    """Frames 0, 6 and 12 of motion_poses (2 deg, 3 mm per frame): (true poses (3,4,4), observations)."""
    poses = motion_poses(13)[[6, 0, 12]]
    mesh = box_and_cylinder_mesh()
    return poses, [render_observation(T, i, mesh=mesh) for T, i in zip(poses, (6, 0, 12))]


# -- Jacobians -----------------------------------------------------------------------------------------------------

def test_feat_rows_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    poses = np.stack([se3.make_pose(so3.random_rotation(rng), rng.normal(0, 0.05, 3) + [0, 0, 0.4])
                      for _ in range(3)])
    edges = []
    for i, j, n in [(0, 1, 12), (1, 2, 8), (0, 2, 5)]:
        x = rng.normal(0.0, 0.04, (n, 3))
        # Noisy correspondences: non-zero residuals, so the test sees the residual's sign and scale.
        edges.append(FeatureEdge(i, j, se3.transform_points(poses[i], x) + rng.normal(0, 0.002, (n, 3)),
                                 se3.transform_points(poses[j], x) + rng.normal(0, 0.002, (n, 3))))
    graph = PoseGraph(L2)
    feat = graph._feat_setup(edges)
    rows = graph._feat_rows(poses, feat)
    assert rows.r.size == 3 * 25
    # r = (T_i^-1 p_i - T_j^-1 p_j) / scale, straight from the definition.
    x0 = se3.transform_points(se3.inverse(poses[0]), edges[0].points_i[:1])
    x1 = se3.transform_points(se3.inverse(poses[1]), edges[0].points_j[:1])
    np.testing.assert_allclose(rows.r[:3], ((x0 - x1) / (L2.feat_scale_mm * 1e-3)).ravel(), atol=1e-12)
    J_num = numeric_jacobian(lambda P: graph._feat_rows(P, feat).r, poses)
    np.testing.assert_allclose(dense_jacobian(rows, 3), J_num, atol=1e-5 * np.abs(J_num).max())


def test_geo_rows_jacobian_matches_finite_differences(rendered):
    poses, obs = rendered
    poses = poses[:2].copy()
    poses[0] = right_perturbed(poses[0], 0.5, 1.0, seed=1)  # off the truth: residuals of about a millimetre
    nodes = [GraphNode(o, T) for o, T in zip(obs[:2], poses)]
    graph = PoseGraph(L2)
    atlas = _Atlas(nodes)
    geo = graph._geo_rows_setup([(0, 1), (1, 0)], [n.obs.sampled_points() for n in nodes],
                                [n.obs.sampled_normals() for n in nodes])
    rows, raw, ok = graph._geo_rows(poses, atlas, geo)
    scale = L2.geo_scale_mm * 1e-3
    assert ok.sum() > 800 and rows.r.size == ok.sum()
    assert 3e-4 < np.sqrt(np.mean(raw[ok] ** 2)) < 3e-3
    np.testing.assert_allclose(rows.r, raw[ok] / scale)
    # Numeric derivative of the raw point-to-plane residual, on rows associated at the base and both sides.
    same = ok.copy()

    def residual(P: np.ndarray) -> np.ndarray:
        _, r, ok_p = graph._geo_rows(P, atlas, geo)
        same[:] &= ok_p
        return r / scale

    J_num = numeric_jacobian(residual, poses)[ok]
    J = dense_jacobian(rows, 2)
    keep = same[ok]
    # A few rows change their projective association under the probe (a pixel boundary is crossed): a jump.
    close = np.all(np.abs(J - J_num) < 1e-4 * np.abs(J).max(), axis=1)
    assert keep.mean() > 0.97 and close[keep].mean() > 0.97, (keep.mean(), close[keep].mean())
    assert np.median(np.abs(J - J_num)[keep]) < 1e-6 * np.abs(J).max()


def test_sdf_rows_jacobian_matches_finite_differences():
    rng = np.random.default_rng(4)
    field = EllipsoidField()
    poses = np.stack([se3.make_pose(so3.random_rotation(rng), rng.normal(0, 0.05, 3) + [0, 0, 0.4])
                      for _ in range(2)])
    x = rng.normal(0.0, 0.03, (2, 40, 3))
    sampled = [se3.transform_points(T, xi) for T, xi in zip(poses, x)]
    graph = PoseGraph(L2)
    rows = graph._sdf_rows(poses, sampled, field)
    known = np.linalg.norm(x.reshape(-1, 3) - field.c, axis=1) < 0.06
    assert 0 < known.sum() < 80 and rows.r.size == known.sum()  # unknown points carry no residual
    np.testing.assert_allclose(rows.r, field.sdf_and_gradient(x.reshape(-1, 3)).sdf[known]
                               / (L2.sdf_scale_mm * 1e-3), atol=1e-9)
    J_num = numeric_jacobian(lambda P: graph._sdf_rows(P, sampled, field).r, poses)
    np.testing.assert_allclose(dense_jacobian(rows, 2), J_num, atol=1e-5 * np.abs(J_num).max())


def silhouette_observation() -> ObjectObservation:
    """A 120x100 crop whose allowed region (object mask) is the L-shape u < 40 or v < 30: its distance transform
    is linear away from the diagonal du = dv, so a bilinear lookup is a smooth residual to difference."""
    h, w = 100, 120
    v, u = np.mgrid[0:h, 0:w]
    obj = (u < 40) | (v < 30)
    K = np.array([[600.0, 0.0, 60.0], [0.0, 600.0, 50.0], [0.0, 0.0, 1.0]])
    z2, z3 = np.zeros((h, w), np.float32), np.zeros((h, w, 3), np.float32)
    return ObjectObservation(0, (0, 0), K, (640, 480), np.zeros((h, w), np.uint8), z2, z3, z3, obj,
                             np.zeros((h, w), bool), obj, np.flatnonzero(obj)[:50], int(obj.sum()), 1.0, 0.0)


def test_mask_rows_jacobian_matches_finite_differences():
    rng = np.random.default_rng(5)
    obs = silhouette_observation()
    dist, _ = obs.silhouette
    # Model points projecting outside the silhouette, clear of its edges, of the diagonal and of the crop border.
    u = rng.uniform(46, 112, 400)
    v = rng.uniform(36, 92, 400)
    good = np.abs((u - 40) - (v - 30)) > 4
    u, v = u[good][:60], v[good][:60]
    z = rng.uniform(0.38, 0.42, u.size)
    q = np.stack([(u - 60) / 600 * z, (v - 50) / 600 * z, z], axis=1)
    T = se3.make_pose(so3.exp(np.array([0.1, -0.2, 0.15])), np.array([0.01, -0.02, 0.4]))
    model = se3.transform_points(se3.inverse(T), q)
    poses = T[None]
    graph = PoseGraph(L2)
    rows = graph._mask_rows(poses, _Atlas([GraphNode(obs, T)]), model, np.ones(1, bool))
    assert rows.r.size == u.size and np.all(rows.r > 0)
    np.testing.assert_allclose(rows.r, dist[np.round(v).astype(int), np.round(u).astype(int)] / L2.mask_scale_px)

    def residual(P: np.ndarray) -> np.ndarray:
        p = se3.transform_points(P[0], model)
        uu, vv = 600 * p[:, 0] / p[:, 2] + 60, 600 * p[:, 1] / p[:, 2] + 50
        return map_coordinates(dist.astype(float), [vv, uu], order=1) / L2.mask_scale_px

    J_num = numeric_jacobian(residual, poses)
    np.testing.assert_allclose(dense_jacobian(rows, 1), J_num, atol=1e-5 * np.abs(J_num).max())


def test_silhouette_distance_counts_the_hand_as_silhouette():
    """The L-shape u < 40 or v < 30, with a hand over the corner block u >= 100, v >= 80."""
    obs = silhouette_observation()
    obs.hand_mask[80:, 100:] = True
    dist, _ = obs.silhouette
    assert np.all(dist[obs.object_mask | obs.hand_mask] == 0)
    assert dist[75, 95] == pytest.approx(np.hypot(5, 5))  # nearest: the hand's corner (80, 100)
    assert not dist.flags.writeable  # computed once per observation and shared by every graph it is in


def test_mask_rows_skip_points_inside_the_silhouette_and_outside_the_crop():
    obs = silhouette_observation()
    T = se3.make_pose(np.eye(3), np.array([0.0, 0.0, 0.4]))
    # Pixels (20, 70) and (80, 10) are inside the L; (90, 70) outside it; (500, 50) outside the crop.
    uv = np.array([[20.0, 70.0], [80.0, 10.0], [90.0, 70.0], [500.0, 50.0]])
    model = np.stack([(uv[:, 0] - 60) / 600 * 0.4, (uv[:, 1] - 50) / 600 * 0.4, np.zeros(4)], axis=1)
    rows = PoseGraph(L2)._mask_rows(T[None], _Atlas([GraphNode(obs, T)]), model, np.ones(1, bool))
    # One residual row, padded with zero rows to the number of projected model points (the term's normaliser).
    assert rows.r.size == 4
    assert rows.r[0] > 0 and np.all(rows.r[1:] == 0) and np.all(rows.Ja[1:] == 0)


def test_silhouette_distance_is_in_pixels():
    dist, grad = silhouette_observation().silhouette  # allowed: u < 40 or v < 30
    assert dist[80, 49] == pytest.approx(10.0, abs=0.05)    # 10 columns right of the L's vertical bar
    assert dist[39, 100] == pytest.approx(10.0, abs=0.05)   # 10 rows below its horizontal bar
    np.testing.assert_allclose(grad[80, 49], [1.0, 0.0], atol=0.02)


@pytest.mark.parametrize("offset_deg", [0.0, 1.0])
def test_pose_rows_jacobian_matches_finite_differences(offset_deg):
    rng = np.random.default_rng(6)
    anchors = np.stack([se3.make_pose(so3.random_rotation(rng), rng.normal(0, 0.05, 3) + [0, 0, 0.4])
                        for _ in range(2)])
    poses = np.stack([right_perturbed(T, offset_deg, 2 * offset_deg, seed=k) for k, T in enumerate(anchors)])
    graph = PoseGraph(L2)
    firm = np.array([1.0, 9.0])  # the second node's rotation held 9 times firmer: its rows 3 times larger
    rows = graph._pose_rows(poses, anchors, firm)
    scale = np.r_[np.full(3, L2.pose_scale_mm * 1e-3), np.full(3, np.radians(L2.pose_scale_deg))]
    expected = se3.log(se3.inverse(anchors) @ poses) / scale
    expected[1, 3:] *= 3.0
    np.testing.assert_allclose(rows.r, expected.ravel(), atol=1e-12)
    J_num = numeric_jacobian(lambda P: graph._pose_rows(P, anchors, firm).r, poses)
    J = dense_jacobian(rows, 2)
    # Exact at the anchor; away from it the term uses the first-order Jacobian Ad_{T^-1} (log's own Jacobian is
    # dropped), good to about |ξ|/2 relative: 1 deg -> under 2 %.
    tol = 1e-6 if offset_deg == 0 else 0.02
    np.testing.assert_allclose(J, J_num, atol=tol * np.abs(J_num).max())


# -- optimisation on rendered views --------------------------------------------------------------------------------

GEO_ONLY = TermWeights(feat=0.0, geo=1.0, sdf=0.0, mask=0.0, pose=0.0)
SDF_ONLY = TermWeights(feat=0.0, geo=0.0, sdf=1.0, mask=0.0, pose=0.0)
PAIRS = [(0, 1), (0, 2), (1, 0), (2, 0), (1, 2), (2, 1)]


def test_geo_term_pulls_the_current_pose_onto_fixed_memory_frames(rendered):
    poses, obs = rendered
    start = right_perturbed(poses[0], 3.0, 5.0, seed=0)
    assert pose_error(start, poses[0])[0] == pytest.approx(3.0) and pose_error(start, poses[0])[1] > 4.9
    nodes = [GraphNode(obs[0], start)] + [GraphNode(o, T, fixed=True) for o, T in zip(obs[1:], poses[1:])]
    sol = PoseGraph(PoseGraphConfig(weights=GEO_ONLY)).optimize(nodes, [], PAIRS, None, None)
    rot, trans = pose_error(sol.poses[0], poses[0])
    assert rot < 0.5 and trans < 1.0, f"{rot:.3f} deg, {trans:.3f} mm"
    np.testing.assert_array_equal(sol.poses[1:], poses[1:])  # fixed nodes never move
    # Exact rendered depth: at the solution the current frame sits on the memory frames' surfaces.
    assert sol.geo_rms_mm < 0.3 and sol.geo_support > 0.9
    assert sol.field_known == 0.0 and sol.iterations <= PoseGraphConfig().iterations


def test_geo_term_refines_free_memory_frames_jointly(rendered):
    poses, obs = rendered
    start = np.stack([right_perturbed(poses[0], 3.0, 5.0, seed=0), poses[1], right_perturbed(poses[2], 1.5, 3.0, 2)])
    nodes = [GraphNode(obs[0], start[0]), GraphNode(obs[1], start[1], fixed=True), GraphNode(obs[2], start[2])]
    sol = PoseGraph(PoseGraphConfig(weights=GEO_ONLY, iterations=10)).optimize(nodes, [], PAIRS, None, None)
    for k in (0, 2):
        rot, trans = pose_error(sol.poses[k], poses[k])
        assert rot < 0.5 and trans < 1.0, f"node {k}: {rot:.3f} deg, {trans:.3f} mm"


def test_sdf_term_pulls_the_current_pose_onto_the_fused_field(rendered):
    poses, obs = rendered
    field = TSDFVolume.around(np.array([0.0, 0.0, 0.01]), 0.16, 0.002, 0.008)
    for o, T in zip(obs[1:], poses[1:]):
        field.integrate(o.depth, o.K, T, o.object_mask)
    assert field.ready
    start = right_perturbed(poses[0], 3.0, 5.0, seed=0)
    nodes = [GraphNode(obs[0], start)] + [GraphNode(o, T, fixed=True) for o, T in zip(obs[1:], poses[1:])]
    cfg = PoseGraphConfig(weights=SDF_ONLY, iterations=10)
    sol = PoseGraph(cfg).optimize(nodes, [], PAIRS, field, None)
    rot, trans = pose_error(sol.poses[0], poses[0])
    assert rot < 0.5 and trans < 1.0, f"{rot:.3f} deg, {trans:.3f} mm"
    assert sol.field_known > 0.9 and sol.field_inliers > 0.95
    # Without a field (or one that is not ready) E_sdf has nothing to say: the pose stays where it started.
    empty = TSDFVolume.around(np.zeros(3), 0.16, 0.002, 0.008)
    sol = PoseGraph(cfg).optimize(nodes, [], PAIRS, empty, None)
    np.testing.assert_allclose(sol.poses[0], start, atol=1e-9)


def test_pose_term_alone_keeps_every_node_at_its_anchor(rendered):
    poses, obs = rendered
    start = np.stack([right_perturbed(T, 2.0, 4.0, seed=k) for k, T in enumerate(poses)])
    nodes = [GraphNode(o, T) for o, T in zip(obs, start)]
    pose_only = TermWeights(feat=0.0, geo=0.0, sdf=0.0, mask=0.0, pose=1.0)
    sol = PoseGraph(PoseGraphConfig(weights=pose_only)).optimize(nodes, [], PAIRS, None, None)
    np.testing.assert_allclose(sol.poses, start, atol=1e-12)
    assert sol.cost == pytest.approx(0.0, abs=1e-20) and sol.iterations == 1


def test_pose_term_weight_trades_the_anchor_against_the_data(rendered):
    poses, obs = rendered
    start = right_perturbed(poses[0], 3.0, 5.0, seed=0)
    nodes = [GraphNode(obs[0], start)] + [GraphNode(o, T, fixed=True) for o, T in zip(obs[1:], poses[1:])]

    def solve(pose_weight: float) -> np.ndarray:
        w = TermWeights(feat=0.0, geo=1.0, sdf=0.0, mask=0.0, pose=pose_weight)
        return PoseGraph(PoseGraphConfig(weights=w, iterations=10)).optimize(nodes, [], PAIRS, None, None).poses[0]

    stiff, soft = solve(1e6), solve(0.05)
    assert pose_error(stiff, start)[0] < 0.01 and pose_error(stiff, start)[1] < 0.02  # held at its anchor
    rot_soft, _ = pose_error(soft, poses[0])
    rot_geo, _ = pose_error(solve(0.0), poses[0])
    # A soft prior lets the data move the pose most of the way, but not as far as the data alone.
    assert rot_soft < 1.5 and rot_soft > rot_geo


def test_a_firmer_rotation_prior_holds_the_rotation_and_lets_the_translation_go(rendered):
    """A node whose rotation_prior is large keeps its start's rotation against the data but is still moved to
    the data's translation (what a frame without a feature consensus gets: its rotation is what the dense terms
    of a symmetric shape cannot tell)."""
    poses, obs = rendered
    start = right_perturbed(poses[0], 3.0, 5.0, seed=0)
    w = TermWeights(feat=0.0, geo=1.0, sdf=0.0, mask=0.0, pose=0.05)

    def solve(firm: float) -> np.ndarray:
        nodes = [GraphNode(obs[0], start, rotation_prior=firm)] + [GraphNode(o, T, fixed=True)
                                                                    for o, T in zip(obs[1:], poses[1:])]
        return PoseGraph(PoseGraphConfig(weights=w, iterations=10)).optimize(nodes, [], PAIRS, None, None).poses[0]

    soft, firm = solve(1.0), solve(1e6)
    assert pose_error(soft, start)[0] > 1.5  # the data turns the soft one most of the way back
    assert pose_error(firm, start)[0] < 0.05
    # The translation the data wants at the held rotation: far nearer the truth than the start's 5 mm.
    assert pose_error(firm, poses[0])[1] < 0.5 * pose_error(start, poses[0])[1]


def test_feature_edges_alone_align_the_current_frame(rendered):
    """E_feat with exact correspondences to a fixed memory frame: the current pose goes to the truth."""
    poses, obs = rendered
    rng = np.random.default_rng(8)
    x = rng.uniform(-0.04, 0.04, (40, 3))
    start = right_perturbed(poses[0], 3.0, 5.0, seed=0)
    nodes = [GraphNode(obs[0], start), GraphNode(obs[1], poses[1], fixed=True)]
    edges = [FeatureEdge(0, 1, se3.transform_points(poses[0], x), se3.transform_points(poses[1], x))]
    w = TermWeights(feat=1.0, geo=0.0, sdf=0.0, mask=0.0, pose=0.0)
    sol = PoseGraph(PoseGraphConfig(weights=w, iterations=10)).optimize(nodes, edges, [(0, 1)], None, None)
    rot, trans = pose_error(sol.poses[0], poses[0])
    assert rot < 1e-3 and trans < 1e-3


def test_accumulate_equals_the_dense_normal_equations():
    """The block-run accumulation adds exactly λ J^T J and λ J^T r of the stacked rows (pair rows included)."""
    rng = np.random.default_rng(9)
    poses = np.stack([se3.make_pose(so3.random_rotation(rng), rng.normal(0, 0.05, 3) + [0, 0, 0.4])
                      for _ in range(3)])
    x = rng.normal(0.0, 0.04, (10, 3))
    edges = [FeatureEdge(i, j, se3.transform_points(poses[i], x) + rng.normal(0, 0.003, (10, 3)),
                         se3.transform_points(poses[j], x)) for i, j in [(0, 1), (2, 1), (0, 2)]]
    graph = PoseGraph(PoseGraphConfig())  # huber: some rows down-weighted, which the rows already carry
    for rows in (graph._feat_rows(poses, graph._feat_setup(edges)),
                 graph._pose_rows(right_perturbed(poses[0], 4.0, 8.0, 3)[None].repeat(3, 0), poses, np.ones(3))):
        H, g = np.zeros((18, 18)), np.zeros(18)
        cost = graph._accumulate(H, g, rows, 0.7)
        J = dense_jacobian(rows, 3)
        np.testing.assert_allclose(H, 0.7 * J.T @ J, atol=1e-9 * np.abs(H).max())
        np.testing.assert_allclose(g, 0.7 * J.T @ rows.r, atol=1e-9 * np.abs(g).max())
        assert cost == pytest.approx(0.7 * rows.r @ rows.r)
