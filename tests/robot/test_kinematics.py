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
