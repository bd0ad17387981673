"""The actor-critic of the PPO learner: observation normalisation inside the module, so a checkpoint carries it."""

from __future__ import annotations

import torch
from torch import nn


class RunningNorm(nn.Module):
    """Running mean and variance of observations (Chan et al.'s parallel update), applied as (x - mean) / std."""

    def __init__(self, dim: int, clip: float = 10.0) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))
        self.clip = clip

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold a batch (B,dim) into the statistics."""
        x = x.reshape(-1, self.mean.numel()).double()
        n = x.shape[0]
        mean, var = x.mean(0), x.var(0, unbiased=False)
        delta = mean - self.mean
        total = self.count + n
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta ** 2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = (x - self.mean.float()) / torch.sqrt(self.var.float() + 1e-8)
        return z.clamp(-self.clip, self.clip)


def _mlp(sizes: list[int], last_gain: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        last = i == len(sizes) - 2
        nn.init.orthogonal_(lin.weight, last_gain if last else 2 ** 0.5)
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """Gaussian policy over corrections and a state-value head, both on normalised observations.

    The actor's last layer starts near zero (gain 0.01): the initial policy's mean correction is ~0, i.e. the
    retargeted replay, which the paper's stage I starts from.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], init_log_std: float) -> None:
        super().__init__()
        self.obs_norm = RunningNorm(obs_dim)
        self.actor = _mlp([obs_dim, *hidden, act_dim], 0.01)
        self.critic = _mlp([obs_dim, *hidden, 1], 1.0)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """(B,A) the deterministic action (evaluation) for raw observations (B,O)."""
        return self.actor(self.obs_norm(obs))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self.obs_norm(obs)).squeeze(-1)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.distributions.Normal, torch.Tensor]:
        z = self.obs_norm(obs)
        mean = self.actor(z)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean)), self.critic(z).squeeze(-1)
