"""A simulation that blows up hands the learner one non-finite observation and reward before its env resets: the
learner must train on, with every parameter finite."""

import torch

from egoaero.policy.config import PPOConfig
from egoaero.policy.ppo import PPO
from egoaero.policy.vec_env import VecStep


class _BlowUp:
    """Two envs with 4-D observations; on the 3rd step of every rollout env 1 diverges (NaN observation and
    reward), fails and resets."""

    num_envs = 2

    def __init__(self) -> None:
        self.t = 0

    def reset(self, seed: int) -> torch.Tensor:
        self.t = 0
        return torch.zeros(2, 4)

    def step(self, action: torch.Tensor) -> VecStep:
        self.t += 1
        obs = torch.full((2, 4), 0.1 * self.t) + action[:, :1]
        final, reward = obs.clone(), torch.ones(2) - action.pow(2).sum(-1)
        terminated = torch.zeros(2, dtype=torch.bool)
        if self.t == 3:
            final[1], reward[1], terminated[1] = float("nan"), float("nan"), True
            obs[1] = 0.0  # the reset's first observation
        stats = {"success": torch.zeros(2), "fail": terminated.float(), "reward_total": reward.clone()}
        return VecStep(obs, final, reward, terminated, torch.zeros(2, dtype=torch.bool), stats)


def test_a_diverged_env_step_is_zeroed_counted_and_does_not_poison_the_learner():
    cfg = PPOConfig(num_envs=2, total_steps=32, rollout_steps=8, epochs=2, minibatches=2, hidden=(16,))
    ppo = PPO(cfg, obs_dim=4, act_dim=3, seed=0, device=torch.device("cpu"))
    curve = ppo.train(_BlowUp())
    assert len(curve) == 2 and all(row["nonfinite"] == 1 for row in curve)
    assert all(bool(torch.isfinite(p).all()) for p in ppo.model.parameters())
    assert all(torch.isfinite(torch.tensor(row["reward"])) for row in curve)
