import numpy as np
import pytest

from egoaero.geometry.surface import SurfaceSamples
from egoaero.hand.model import OpenHand
from egoaero.hand.skeleton import FINGERS
from egoaero.synth.grasp import synthesize_grasp
from egoaero.synth.objects import OBJECT_NAMES, make_object


@pytest.fixture(scope="module")
def hand() -> OpenHand:
    return OpenHand()


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_grasp_touches_without_penetrating(hand, name):
    rng = np.random.default_rng(3)
    obj = make_object(name, rng)
    surface = SurfaceSamples.from_mesh(obj.mesh, 20000, rng)
    grasp = synthesize_grasp(hand, obj.grasp, surface, rng, contact_gap=0.001, palm_clearance=0.003)
    v = hand.forward(grasp.hand_in_object, grasp.closed_rotvecs).vertices
    dist, idx = surface.nearest(v)
    side = np.einsum("ij,ij->i", v - surface.points[idx], surface.normals[idx])
    signed = np.where(side < 0, -dist, dist)
    assert signed.min() > -0.002, "the closed hand penetrates the object"
    assert v[:, 2].min() > -0.002, "the hand goes through the table"
    # Fingers close until they touch: at least two fingers, one of them the thumb or the opposing fingertips.
    finger_gap = [signed[hand.regions.finger == f].min() for f in range(5)]
    touching = [f for f, d in zip(FINGERS, finger_gap) if d < 0.003]
    assert len(touching) >= 2, f"only {touching} touch ({np.round(finger_gap, 4)})"
    if obj.grasp.kind == "side":  # power grasps touch with the fingertip pads
        pads = [signed[hand.regions.pad_vertices(f)].min() for f in FINGERS[1:]]
        assert min(pads) < 0.003, f"no fingertip pad touches ({np.round(pads, 4)})"
