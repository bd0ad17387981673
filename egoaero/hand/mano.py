"""MANO through smplx (optional extra: `pip install 'egoaero[mano]'`), with the open hand's outputs.

`ManoHand.forward` returns the same HandState as `egoaero.hand.model.OpenHand.forward`: vertices (..., 778, 3),
the 21 keypoints in MANO keypoint order (egoaero.hand.skeleton) and the 16 bone-to-frame transforms in MANO's
kinematic order. smplx gives MANO's 16 joints; the 5 fingertips are the standard MANO tip vertices.

The model file is not shipped (its licence forbids redistribution): download MANO_RIGHT.pkl (and MANO_LEFT.pkl
for left hands) from https://mano.is.tue.mpg.de. The official files hold some arrays as `chumpy` objects, and
chumpy does not import on current numpy/Python; the file is therefore read here without chumpy and handed to
smplx as arrays, so the extra needs smplx alone.

Bone frames: MANO's bones have no "along the bone" axis; a bone's frame is the model's axes at rest, with its
origin at the bone's joint, so bone_transforms[..., b, :3, :3] is the accumulated rotation of bone b and
bone_transforms[..., b, :3, 3] its posed joint.
"""

from __future__ import annotations

import contextlib
import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from egoaero.config import ConfigError
from egoaero.geometry import so3
from egoaero.hand.model import HandState
from egoaero.hand.skeleton import BONE_PARENTS, FINGER_BONES, FINGER_KEYPOINTS, NUM_BONES, NUM_KEYPOINTS

MANO_URL = "https://mano.is.tue.mpg.de"
MISSING_PACKAGE = "MANO needs the optional extra: pip install 'egoaero[mano]' (smplx)"
# The standard MANO fingertip vertices (as hand estimators and dex-retargeting use them).
TIP_VERTICES: dict[str, int] = {"thumb": 745, "index": 317, "middle": 444, "ring": 556, "little": 673}
NUM_VERTICES = 778
_REQUIRED_ARRAYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f",
                    "hands_components", "hands_mean")


class ManoError(ConfigError):
    """MANO cannot be used: the optional package or the model file is missing or invalid; str() is one line.

    A ConfigError, so the CLI and the stages report it as one line and exit 2 (egoaero.cli_support).
    """


def _model_file_name(is_rhand: bool) -> str:
    return "MANO_RIGHT.pkl" if is_rhand else "MANO_LEFT.pkl"


def _should_be(is_rhand: bool) -> str:
    return f"it should be the {_model_file_name(is_rhand)} from {MANO_URL} (we cannot ship it)"


def import_smplx() -> Any:
    """The smplx module, or ManoError saying which extra to install."""
    try:
        import smplx
    except ImportError as err:
        if err.name in (None, "smplx"):
            raise ManoError(MISSING_PACKAGE) from None
        raise ManoError(f"MANO: importing smplx failed ({err}); reinstall with pip install 'egoaero[mano]'") from None
    return smplx


class _ChumpyArray:
    """Stands in for any chumpy object while unpickling; its array is the state's `x`."""

    def __setstate__(self, state: Any) -> None:
        self.state = state


class _ChumpyFreeUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if module == "chumpy" or module.startswith("chumpy."):
            return _ChumpyArray
        if module.startswith("scipy.sparse"):  # old files name private modules (scipy.sparse.csc)
            import scipy.sparse

            return getattr(scipy.sparse, name)
        return super().find_class(module, name)


def _as_array(value: Any, key: str, path: Path, is_rhand: bool) -> np.ndarray:
    if isinstance(value, _ChumpyArray):
        state = value.state if isinstance(value.state, dict) else {}
        if "x" not in state:
            raise ManoError(f"{path}: {key} is a chumpy expression, not an array; {_should_be(is_rhand)}")
        value = state["x"]
    if hasattr(value, "toarray"):  # scipy sparse (J_regressor)
        value = value.toarray()
    return np.asarray(value)


def resolve_model_path(model_path: str | Path, is_rhand: bool = True) -> Path:
    """The model file: model_path itself, or MANO_RIGHT.pkl / MANO_LEFT.pkl inside it when it is a folder."""
    path = Path(model_path).expanduser()
    if path.is_dir():
        path = path / _model_file_name(is_rhand)
    if not path.is_file():
        raise ManoError(f"{path}: MANO model not found; {_should_be(is_rhand)}")
    return path


def load_model_data(model_path: str | Path, is_rhand: bool = True) -> dict[str, np.ndarray]:
    """The MANO model's arrays (v_template (778,3) metres, shapedirs, posedirs, J_regressor (16,778), weights,
    kintree_table, f, hands_components, hands_mean), read without chumpy. ManoError naming the path when the file
    is missing or is not a MANO model."""
    path = resolve_model_path(model_path, is_rhand)
    try:
        with open(path, "rb") as f:
            raw = _ChumpyFreeUnpickler(f, encoding="latin1").load()
    except Exception as err:  # noqa: BLE001 - any unpickling failure means "not a MANO file"
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ManoError(f"{path}: not a MANO model (unreadable: {reason}); {_should_be(is_rhand)}") from None
    if not isinstance(raw, dict):
        raise ManoError(f"{path}: not a MANO model (not a mapping of arrays); {_should_be(is_rhand)}")
    missing = [key for key in _REQUIRED_ARRAYS if key not in raw]
    if missing:
        raise ManoError(f"{path}: not a MANO model (missing {', '.join(missing)}); {_should_be(is_rhand)}")
    data = {key: _as_array(raw[key], key, path, is_rhand) for key in _REQUIRED_ARRAYS}
    v = data["v_template"]
    if v.ndim != 2 or v.shape[1] != 3 or len(v) <= max(TIP_VERTICES.values()):
        raise ManoError(f"{path}: not a MANO model (v_template has shape {v.shape}); {_should_be(is_rhand)}")
    parents = data["kintree_table"][0].astype(np.int64).copy()
    parents[0] = -1
    if data["J_regressor"].shape != (NUM_BONES, len(v)) or not np.array_equal(parents, BONE_PARENTS):
        raise ManoError(f"{path}: not a MANO model (not MANO's 16-joint hand skeleton); {_should_be(is_rhand)}")
    return data


class ManoHand:
    """MANO posed through smplx, with OpenHand's outputs (HandState).

    model_path: MANO_RIGHT.pkl / MANO_LEFT.pkl, or the folder holding them.
    flat_hand_mean: True (the default, as hand estimators output it) when a zero hand pose is the flat hand;
        False when poses are offsets from MANO's mean hand pose.
    device: torch device for the forward pass ("cpu", "cuda").
    """

    def __init__(self, model_path: str | Path, is_rhand: bool = True, flat_hand_mean: bool = True,
                 device: str = "cpu") -> None:
        smplx = import_smplx()
        data = load_model_data(model_path, is_rhand)
        import torch
        from smplx.utils import Struct

        self.model_path = resolve_model_path(model_path, is_rhand)
        self.is_rhand = is_rhand
        self.device = torch.device(device)
        self._torch = torch
        # smplx prints a warning about 10 shape coefficients to stdout, which carries `egoaero eval`'s JSON.
        with contextlib.redirect_stdout(io.StringIO()):
            self.layer = smplx.MANO(str(self.model_path), is_rhand=is_rhand, data_struct=Struct(**data),
                                    use_pca=False, flat_hand_mean=flat_hand_mean, batch_size=1,
                                    dtype=torch.float64).to(self.device)
        self.faces = data["f"].astype(np.int64)
        self.num_betas = int(self.layer.num_betas)

    @property
    def num_vertices(self) -> int:
        return int(self.layer.v_template.shape[0])

    def forward(self, pose: np.ndarray, betas: np.ndarray, transl: np.ndarray) -> HandState:
        """Pose MANO (vectorised over leading dimensions).

        pose: (...,48) axis-angle, radians: global orient (3) then the 15 finger joints (45), MANO order.
        betas: (...,10) or (10,) shape coefficients.
        transl: (...,3) metres, added after the global rotation (which turns about the shaped hand's wrist joint).
        Output arrays are in the frame of pose and transl (camera or world), metres.
        """
        torch = self._torch
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape[-1:] != (48,):
            raise ValueError(f"MANO pose must have shape (..., 48), got {pose.shape}")
        lead = pose.shape[:-1]
        n = int(np.prod(lead, dtype=np.int64))
        betas = np.broadcast_to(np.asarray(betas, dtype=np.float64), (*lead, self.num_betas)).reshape(n, -1)
        transl = np.broadcast_to(np.asarray(transl, dtype=np.float64), (*lead, 3)).reshape(n, 3)

        def tensor(a: np.ndarray) -> Any:
            return torch.tensor(np.array(a), dtype=torch.float64, device=self.device)

        flat = pose.reshape(n, 48)
        with torch.no_grad():
            out = self.layer(betas=tensor(betas), global_orient=tensor(flat[:, :3]), hand_pose=tensor(flat[:, 3:]),
                             transl=tensor(transl), return_full_pose=True)
        vertices = out.vertices.cpu().numpy()
        joints16 = out.joints.cpu().numpy()[:, :NUM_BONES]
        local = so3.exp(out.full_pose.cpu().numpy().reshape(n, NUM_BONES, 3))  # includes the mean pose if used
        bones = np.tile(np.eye(4), (n, NUM_BONES, 1, 1))
        bones[:, 0, :3, :3] = local[:, 0]
        for bone in range(1, NUM_BONES):
            bones[:, bone, :3, :3] = bones[:, BONE_PARENTS[bone], :3, :3] @ local[:, bone]
        bones[:, :, :3, 3] = joints16
        keypoints = np.zeros((n, NUM_KEYPOINTS, 3))
        keypoints[:, 0] = joints16[:, 0]
        for finger, bone_ids in FINGER_BONES.items():
            kps = FINGER_KEYPOINTS[finger]
            for k, bone in enumerate(bone_ids):
                keypoints[:, kps[k]] = joints16[:, bone]
            keypoints[:, kps[3]] = vertices[:, TIP_VERTICES[finger]]
        return HandState(vertices=vertices.reshape(*lead, -1, 3), joints=keypoints.reshape(*lead, NUM_KEYPOINTS, 3),
                         bone_transforms=bones.reshape(*lead, NUM_BONES, 4, 4))


def load_mano(model_path: str | Path, is_rhand: bool = True, flat_hand_mean: bool = True,
              device: str = "cpu") -> ManoHand:
    """A ManoHand (ManoError with one line when smplx or the model file is missing)."""
    return ManoHand(model_path, is_rhand=is_rhand, flat_hand_mean=flat_hand_mean, device=device)
