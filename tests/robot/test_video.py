"""Rollout videos (policy.video): the MP4 writer, the one-line refusal without a render device, and a rendered
rollout on the hand-made task that scores exactly as the unrendered one, and the synthetic renderer still working after
it in the same process."""

import cv2
import numpy as np
import pytest
import trimesh
from conftest import T, write_still_task

from egoaero.config import ConfigError
from egoaero.policy.config import PolicyConfig
from egoaero.robot.config import EnvConfig
from egoaero.robot.video import rendering_env, write_mp4


def test_write_mp4_writes_every_frame_and_nothing_on_failure(tmp_path):
    frames = [np.full((48, 64, 3), (10 * k, 255 - 10 * k, 128), np.uint8) for k in range(12)]
    path = tmp_path / "rollout.mp4"
    write_mp4(frames, path, 30.0)
    cap = cv2.VideoCapture(str(path))
    read = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        read.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    assert len(read) == 12 and read[0].shape == (48, 64, 3)
    assert np.abs(read[5].astype(int) - frames[5]).mean() < 8  # lossy, but the colour survives
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rollout.mp4"]  # no temp file left
    with pytest.raises(ValueError, match="no frames"):
        write_mp4([], tmp_path / "empty.mp4", 30.0)
    assert not (tmp_path / "empty.mp4").exists()


def test_no_render_device_is_refused_with_what_to_install_or_set():
    def no_device(**kw):
        raise RuntimeError("failed to find a rendering device")

    with pytest.raises(ConfigError, match="policy.video=cpu needs a SAPIEN render device.*policy.video=none"):
        rendering_env(no_device, "cpu")

    def other(**kw):
        raise RuntimeError("something else")

    with pytest.raises(RuntimeError, match="something else"):
        rendering_env(other, "cpu")
    with pytest.raises(ValueError, match="policy.video must be one of"):
        PolicyConfig(video="vulkan")


def test_a_rendered_rollout_records_every_state_and_scores_as_the_unrendered_one(tmp_path):
    from egoaero.policy.policies import make_policy
    from egoaero.robot.env import make_env
    from egoaero.robot.evaluate import run_rollout

    task = write_still_task(tmp_path / "still")

    def make(**render):
        return make_env(task, EnvConfig(), early_termination=False, reward_mode="none", **render)

    try:
        env = rendering_env(make, "cpu")
    except ConfigError as err:
        pytest.skip(f"this machine has no SAPIEN render device: {err}")
    policy = make_policy("replay", tmp_path)
    video: list[np.ndarray] = []
    rendered = run_rollout(env, policy, seed=0, video=video)
    env.close()
    plain_env = make()
    plain = run_rollout(plain_env, policy, seed=0)
    plain_env.close()
    assert len(video) == T and video[0].shape == (512, 512, 3) and video[0].dtype == np.uint8
    assert video[0].std() > 5  # a picture, not a blank frame
    assert rendered.errors == plain.errors
    np.testing.assert_array_equal(rendered.object_poses, plain.object_poses)

    # ManiSkill switched SAPIEN's process-global camera shader to its "minimal" pack: the synthetic renderer, made
    # after it, must still get depth and segmentation.
    from egoaero.synth.render import Renderer

    K = np.array([[200.0, 0.0, 80.0], [0.0, 200.0, 60.0], [0.0, 0.0, 1.0]])
    renderer = Renderer(160, 120, K, 0.5)
    renderer.add_mesh("box", trimesh.creation.box(extents=(0.1, 0.1, 0.1)), (0.8, 0.2, 0.2))
    renderer.set_pose("box", np.eye(4))
    camera = np.eye(4)
    camera[2, 3] = -0.5  # 0.5 m in front of the box, looking along +z (OpenCV axes)
    frame = renderer.render(camera)
    assert frame.depth.max() == pytest.approx(0.45, abs=0.01) and (frame.segmentation > 0).any()
