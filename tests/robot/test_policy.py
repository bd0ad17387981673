"""Policy learning on the hand-made task: correction and residual actions, PPO determinism and exact resume, the
learned policies in the evaluate stage's rollout."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import write_still_task

from egoaero.policy.config import CorrectionBounds, PolicyConfig, PPOConfig
from egoaero.robot.config import EnvConfig

SMALL = PPOConfig(num_envs=2, total_steps=40, rollout_steps=10, epochs=2, minibatches=2, hidden=(32, 32),
                  checkpoint_every=1)


@pytest.fixture(scope="module")
def task(tmp_path_factory):
    return write_still_task(tmp_path_factory.mktemp("task") / "still")


def test_a_zero_correction_is_the_replay_and_a_full_one_moves_each_joint_by_its_bound(task):
    from egoaero.policy.actions import corrected_action, correction_scale
    from egoaero.robot.env import make_env

    env = make_env(task, EnvConfig())
    u = env.unwrapped
    env.reset(seed=0)
    bounds = CorrectionBounds(root_position=0.01, root_rotation=0.1, joints=0.2)
    scale = correction_scale(u, bounds)
    assert scale[:3].tolist() == pytest.approx([0.01] * 3) and scale[3:6].tolist() == pytest.approx([0.1] * 3)
    assert scale[6:].tolist() == pytest.approx([0.2] * (len(scale) - 6))
    ref = u.reference_action(u.frame + 1)
    torch.testing.assert_close(corrected_action(u, torch.zeros(1, len(scale)), scale), ref)
    torch.testing.assert_close(corrected_action(u, torch.full((1, len(scale)), 3.0), scale), ref + scale)  # clipped
    env.close()


def _train(task, resume, total_steps, stage="tracking", tracking=None):
    from egoaero.policy.train import train_policy

    cfg = PolicyConfig(kind=stage, seed=3, ppo=replace(SMALL, total_steps=total_steps))
    return train_policy(task, EnvConfig(), cfg, stage, resume, tracking)


def test_training_is_deterministic_and_a_killed_run_resumes_exactly(task, tmp_path):
    whole = _train(task, tmp_path / "a.pt", 40)  # 2 iterations of 2 envs x 10 steps
    assert whole.iteration == 2 and len(whole.curve) == 2
    assert {"reward_wrist", "reward_finger", "reward_smooth", "success", "fail"} <= set(whole.curve[0])
    # "killed" after the first iteration's checkpoint: a 1-iteration budget writes it, the 2-iteration run resumes
    _train(task, tmp_path / "b.pt", 20)
    resumed = _train(task, tmp_path / "b.pt", 40)
    for a, b in zip(whole.model.state_dict().values(), resumed.model.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert [r["reward"] for r in whole.curve] == [r["reward"] for r in resumed.curve]


def test_the_tracking_policy_rolls_out_from_its_checkpoint(task, tmp_path):
    from egoaero.policy.policies import TrackingPolicy, make_policy
    from egoaero.robot.env import make_env
    from egoaero.robot.evaluate import run_rollout

    ppo = _train(task, tmp_path / "c.pt", 20)
    (tmp_path / "run" / "train_tracking").mkdir(parents=True)
    ppo.save(tmp_path / "run" / "train_tracking" / "policy.pt")
    policy = make_policy("tracking", tmp_path / "run")
    assert isinstance(policy, TrackingPolicy)
    env = make_env(task, EnvConfig(), early_termination=False, reward_mode="none")
    rollout = run_rollout(env, policy, seed=0)
    env.close()
    assert rollout.steps == 19 and np.isfinite(rollout.errors.E_ft)
    with pytest.raises(Exception, match="train_tracking"):
        make_policy("tracking", tmp_path / "elsewhere")


def test_stage_II_observations_start_with_stage_I_ones(task):
    from egoaero.robot.env import make_env

    a, b = make_env(task, EnvConfig(), stage="tracking"), make_env(task, EnvConfig(), stage="residual")
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    torch.testing.assert_close(ob[:, :oa.shape[1]], oa)  # what lets the frozen pi_I read a stage II observation
    a.close()
    b.close()


def test_the_residual_trains_on_the_frozen_tracking_policy_and_rolls_out(task, tmp_path):
    from egoaero.policy.policies import ResidualPolicy, make_policy
    from egoaero.robot.env import make_env
    from egoaero.robot.evaluate import run_rollout

    run = tmp_path / "run"
    (run / "train_tracking").mkdir(parents=True)
    (run / "train_residual").mkdir()
    _train(task, tmp_path / "t.pt", 20).save(run / "train_tracking" / "policy.pt")
    with pytest.raises(Exception, match="train_residual"):
        make_policy("residual", run)
    res = _train(task, tmp_path / "r.pt", 20, "residual", run / "train_tracking" / "policy.pt")
    assert res.meta["stage"] == "residual" and "reward_object" in res.curve[0]
    res.save(run / "train_residual" / "policy.pt")
    policy = make_policy("residual", run)
    assert isinstance(policy, ResidualPolicy) and policy.stage == "residual"
    env = make_env(task, EnvConfig(), stage="residual", early_termination=False, reward_mode="none")
    rollout = run_rollout(env, policy, seed=0)
    env.close()
    assert rollout.steps == 19 and np.isfinite(rollout.errors.E_t)


def test_the_gpu_preset_scales_the_budget_and_a_machine_without_cuda_is_told_at_start(tmp_path):
    from egoaero.config import ConfigError, build_section, compose
    from egoaero.pipeline.retarget import robot_config
    from egoaero.policy.train import train_policy

    params = compose(["+hardware=gpu"])
    cfg = build_section(PolicyConfig, params, "policy")
    env_cfg = robot_config(params).env
    assert env_cfg.sim_backend == "physx_cuda" and cfg.ppo.device == "cuda"
    assert cfg.ppo.num_envs >= 512 and cfg.ppo.total_steps >= 100 * PPOConfig().total_steps
    if torch.cuda.is_available():
        pytest.skip("a CUDA machine: the refusal is for machines without one")
    with pytest.raises(ConfigError, match="physx_cuda need a CUDA GPU"):
        train_policy(tmp_path / "no_task_needed", env_cfg, cfg, "tracking", tmp_path / "ckpt.pt")
