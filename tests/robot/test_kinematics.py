import numpy as np
import pytest
import torch

import pytorch_kinematics as pk
from egoaero.robot.hand import robot_hand
from egoaero.robot.kinematics import KinematicTree


@pytest.fixture(scope="module")
def spec():
    return robot_hand("inspire_right")


def test_forward_matches_pytorch_kinematics_with_mimics_resolved(spec):
    tree = spec.tree
    rng = np.random.default_rng(0)
    q = rng.uniform(np.maximum(tree.lower, -1.0), np.minimum(tree.upper, 1.0), (16, len(tree.driven)))
    poses = tree.forward(q)
    chain = pk.build_chain_from_urdf(spec.urdf.read_bytes()).to(dtype=torch.float64)
    values = tree.joint_values(q)
    full = np.stack([values[n] for n in chain.get_joint_parameter_names()], axis=1)
    for name, tf in chain.forward_kinematics(torch.tensor(full)).items():
        np.testing.assert_allclose(tf.get_matrix().numpy(), poses[:, tree.link_index(name)], atol=1e-6)


def test_mimic_chain_resolves_to_the_driven_joint(spec):
    tree = spec.tree
    assert len(tree.driven) == 14  # 6 root + 2 wrist + 6 finger joints; the 6 mimics are not driven
    q = np.zeros((1, len(tree.driven)))
    pitch = tree.driven.index("right_hand_thumb_CMC_pitch_joint")
    q[0, pitch] = -0.3
    v = tree.joint_values(q)
    mcp = 1.3333333333333335 * -0.3 - 0.08144869842640205
    assert v["right_hand_thumb_MCP_joint"][0] == pytest.approx(mcp)
    assert v["right_hand_thumb_IP_joint"][0] == pytest.approx(0.5 * mcp)  # IP mimics MCP, itself a mimic


def test_a_urdf_without_a_single_root_is_refused():
    two_roots = b"<robot name='r'><link name='a'/><link name='b'/></robot>"
    with pytest.raises(ValueError, match="one root link"):
        KinematicTree(two_roots)


def test_point_jacobian_matches_finite_differences_of_forward(spec):
    # points on several links (the thumb's mimic chain and a prismatic root included), against central differences
    tree = spec.tree
    rng = np.random.default_rng(3)
    q = rng.uniform(np.maximum(tree.lower, -1.0), np.minimum(tree.upper, 1.0), (5, len(tree.driven)))
    links = list(spec.tip_links) + ["right_hand_thumb_proximal", "right_hand_hand_base_link"]
    local = rng.normal(0, 0.02, (9, 3))
    rows = np.array([0, 1, 2, 3, 4, 5, 6, 0, 5])

    def points(qq):
        poses = tree.forward(qq, links)[:, rows]
        return np.einsum("npij,pj->npi", poses[..., :3, :3], local) + poses[..., :3, 3]

    x, J = tree.point_jacobian(q, links, local, rows)
    np.testing.assert_allclose(x, points(q), atol=1e-12)
    eps = 1e-6
    fd = np.stack([(points(q + eps * np.eye(len(tree.driven))[d]) - points(q - eps * np.eye(len(tree.driven))[d]))
                   / (2 * eps) for d in range(len(tree.driven))], axis=-1)
    np.testing.assert_allclose(J, fd, atol=1e-7)
    assert np.abs(J[..., :3]).max() > 0.5  # the root's prismatic columns move every point
