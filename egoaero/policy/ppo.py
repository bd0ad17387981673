"""Proximal policy optimisation, compact and on torch, in the shape of ManiSkill's baseline ppo.py.

Why our own and not stable-baselines3: SB3 wants numpy envs and its own VecEnv (the physx_cuda envs hand out torch
tensors on the GPU), and exact resume needs the env seeding below, which SB3's rollout loop does not do.

Each iteration resets every env with a seed derived from (seed, iteration) and collects `rollout_steps` steps per
env; episodes that end inside the iteration reset at once (reference-state initialization draws their start
frames). Because no env state crosses an iteration boundary, a checkpoint at the boundary (model, optimiser,
return normaliser, generator, curve) resumes a killed run exactly: same seed, same result, killed or not.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import torch

from egoaero.io.atomic import atomic_write_bytes
from egoaero.policy.config import PPOConfig
from egoaero.policy.networks import ActorCritic

CHECKPOINT_FORMAT = "egoaero-ppo-1"


@dataclass
class ReturnScale:
    """Rewards divided by the running std of the discounted return (as SB3's VecNormalize): the value targets keep
    a unit scale whatever the reward weights."""

    gamma: float
    mean: float = 0.0
    var: float = 1.0
    count: float = 1e-4
    returns: list[float] = field(default_factory=list)

    def __call__(self, reward: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        ret = torch.as_tensor(self.returns, dtype=torch.float64) if self.returns else torch.zeros(len(reward),
                                                                                                 dtype=torch.float64)
        ret = ret * self.gamma + reward.double().cpu()
        n, m, v = len(ret), float(ret.mean()), float(ret.var(unbiased=False))
        delta, total = m - self.mean, self.count + n
        self.mean += delta * n / total
        self.var = (self.var * self.count + v * n + delta ** 2 * self.count * n / total) / total
        self.count = total
        self.returns = (ret * (~done.cpu()).double()).tolist()
        return reward / float(max(self.var, 1e-8) ** 0.5)


def _iteration_seed(seed: int, iteration: int, num_envs: int) -> int:
    return (seed * 1_000_003 + iteration * num_envs) % (2 ** 31 - num_envs)


class PPO:
    """The learner: call :meth:`train` with a vector env (egoaero.policy.vec_env)."""

    def __init__(self, cfg: PPOConfig, obs_dim: int, act_dim: int, seed: int, device: torch.device) -> None:
        torch.manual_seed(seed)
        self.cfg, self.seed, self.device = cfg, seed, device
        self.model = ActorCritic(obs_dim, act_dim, tuple(cfg.hidden), cfg.init_log_std).to(device)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=cfg.learning_rate, eps=1e-5)
        self.generator = torch.Generator(device="cpu").manual_seed(seed)
        self.scale = ReturnScale(cfg.gamma)
        self.iteration = 0
        self.curve: list[dict[str, Any]] = []
        self.meta: dict[str, Any] = {}  # what the policy's user must know (e.g. the action bounds), saved with it

    @property
    def iterations(self) -> int:
        c = self.cfg
        return max(1, -(-c.total_steps // (c.num_envs * c.rollout_steps)))

    # --- checkpoints ---------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"format": CHECKPOINT_FORMAT, "config": asdict(self.cfg), "seed": self.seed,
                "obs_dim": self.model.obs_norm.mean.numel(), "act_dim": self.model.log_std.numel(),
                "model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                "generator": self.generator.get_state(), "torch_rng": torch.get_rng_state(),
                "scale": asdict(self.scale), "iteration": self.iteration, "curve": self.curve, "meta": self.meta}

    def save(self, path: Path) -> None:
        import io

        buf = io.BytesIO()
        torch.save(self.state_dict(), buf)
        atomic_write_bytes(path, buf.getvalue())

    def load(self, state: dict[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])
        self.scale = ReturnScale(**state["scale"])
        self.iteration, self.curve = int(state["iteration"]), list(state["curve"])
        self.meta = dict(state.get("meta", {}))

    # --- training ------------------------------------------------------------------------------------------------
    def _randn(self, shape) -> torch.Tensor:
        return torch.randn(shape, generator=self.generator).to(self.device)

    def collect(self, venv) -> tuple[dict[str, torch.Tensor], dict[str, float]]:
        """One iteration's rollout: (S,N,...) tensors and the iteration's logged means."""
        S, N = self.cfg.rollout_steps, venv.num_envs
        obs = venv.reset(_iteration_seed(self.seed, self.iteration, N))
        keys = ("obs", "actions", "logp", "values", "rewards", "dones", "next_values")
        buf: dict[str, list[torch.Tensor]] = {k: [] for k in keys}
        sums: dict[str, float] = {}
        episodes = {"n": 0, "success": 0.0, "fail": 0.0, "length": 0.0}
        length = torch.zeros(N)
        nonfinite = 0  # env steps whose observation or reward was not finite (zeroed; the env failed and reset)
        for _ in range(S):
            with torch.no_grad():
                dist, value = self.model.distribution(obs)
                action = dist.mean + dist.stddev * self._randn(dist.mean.shape)
                logp = dist.log_prob(action).sum(-1)
            step, bad = venv.step(action).finite()
            nonfinite += bad
            done = step.terminated | step.truncated
            with torch.no_grad():
                # bootstrap through time-limit truncations only; a terminated episode has no future reward
                next_value = self.model.value(step.final_obs) * (~step.terminated).float()
            buf["obs"].append(obs)
            buf["actions"].append(action)
            buf["logp"].append(logp)
            buf["values"].append(value)
            buf["rewards"].append(self.scale(step.reward, done))
            buf["dones"].append(done.float())
            buf["next_values"].append(next_value)
            for k, v in step.stats.items():
                if k.startswith("reward_"):
                    sums[k] = sums.get(k, 0.0) + float(v.mean())
            sums["reward"] = sums.get("reward", 0.0) + float(step.reward.mean())
            length += 1
            d = done.cpu()
            if d.any():
                episodes["n"] += int(d.sum())
                episodes["success"] += float(step.stats["success"].cpu()[d].sum())
                episodes["fail"] += float(step.stats["fail"].cpu()[d].sum())
                episodes["length"] += float(length[d].sum())
                length[d] = 0
            obs = step.obs
        batch = {k: torch.stack(v) for k, v in buf.items()}
        with torch.no_grad():
            # the iteration's end cuts every running episode: bootstrap it from its last observation
            batch["next_values"][-1] = torch.where(batch["dones"][-1].bool(), batch["next_values"][-1],
                                                   self.model.value(obs))
        log = {k: v / S for k, v in sums.items()}
        n = max(episodes["n"], 1)
        log.update(episodes=episodes["n"], success=episodes["success"] / n, fail=episodes["fail"] / n,
                   episode_length=episodes["length"] / n if episodes["n"] else float(S), nonfinite=nonfinite)
        return batch, log

    def advantages(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE(lambda) with per-step bootstraps (next_values is 0 after a termination, V(s') otherwise)."""
        c = self.cfg
        r, v, nv, d = batch["rewards"], batch["values"], batch["next_values"], batch["dones"]
        adv = torch.zeros_like(r)
        last = torch.zeros_like(r[0])
        for t in reversed(range(len(r))):
            delta = r[t] + c.gamma * nv[t] - v[t]
            last = delta + c.gamma * c.gae_lambda * (1.0 - d[t]) * last
            adv[t] = last
        return adv, adv + v

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        c = self.cfg
        adv, ret = self.advantages(batch)
        obs = batch["obs"].reshape(-1, batch["obs"].shape[-1])
        self.model.obs_norm.update(obs)
        act = batch["actions"].reshape(-1, batch["actions"].shape[-1])
        logp_old, adv, ret = batch["logp"].reshape(-1), adv.reshape(-1), ret.reshape(-1)
        B = len(obs)
        mb = B // c.minibatches
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "approx_kl": 0.0, "clip_fraction": 0.0}
        updates = 0
        for _ in range(c.epochs):
            perm = torch.randperm(B, generator=self.generator).to(self.device)
            kl_epoch = 0.0
            for i in range(c.minibatches):
                idx = perm[i * mb:(i + 1) * mb]
                dist, value = self.model.distribution(obs[idx])
                logp = dist.log_prob(act[idx]).sum(-1)
                ratio = (logp - logp_old[idx]).exp()
                a = adv[idx]
                a = (a - a.mean()) / (a.std() + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - c.clip_coef, 1 + c.clip_coef)).mean()
                vl = 0.5 * ((value - ret[idx]) ** 2).mean()
                loss = pg + c.value_coef * vl - c.entropy_coef * dist.entropy().sum(-1).mean()
                self.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.model.parameters(), c.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    kl = float(((ratio - 1) - (logp - logp_old[idx])).mean())
                stats["policy_loss"] += pg.item()
                stats["value_loss"] += vl.item()
                stats["approx_kl"] += kl
                stats["clip_fraction"] += float(((ratio - 1).abs() > c.clip_coef).float().mean())
                kl_epoch += kl / c.minibatches
                updates += 1
            if c.target_kl and kl_epoch > c.target_kl:
                break
        out = {k: v / max(updates, 1) for k, v in stats.items()}
        out["std"] = float(self.model.log_std.exp().mean())
        return out

    def train(self, venv, checkpoint: Path | None = None,
              progress: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
        """Run the remaining iterations; every `checkpoint_every` iterations (and at the end) the state is saved to
        `checkpoint` so that a killed run resumes from there. Returns the learning curve (one row per iteration)."""
        c = self.cfg
        steps_per_iter = c.num_envs * c.rollout_steps
        while self.iteration < self.iterations:
            t0 = time.perf_counter()
            batch, log = self.collect(venv)
            t1 = time.perf_counter()
            log.update(self.update(batch))
            t2 = time.perf_counter()
            self.iteration += 1
            log.update(iteration=self.iteration, steps=self.iteration * steps_per_iter,
                       collect_seconds=round(t1 - t0, 3), update_seconds=round(t2 - t1, 3),
                       steps_per_s=round(steps_per_iter / max(t2 - t0, 1e-9), 1))
            log["seconds"] = round((self.curve[-1]["seconds"] if self.curve else 0.0) + t2 - t0, 3)
            self.curve.append({k: (round(v, 5) if isinstance(v, float) else v) for k, v in log.items()})
            if checkpoint is not None and (self.iteration % c.checkpoint_every == 0 or self.iteration == self.iterations):
                self.save(checkpoint)
            if progress is not None:
                progress(self.curve[-1])
        return self.curve


def load_checkpoint(path: Path) -> dict[str, Any]:
    """A checkpoint written by :meth:`PPO.save`; a file that is not one is a ValueError naming it."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises several types for a truncated or foreign file
        raise ValueError(f"{path}: not a readable policy checkpoint ({e.__class__.__name__}: {e})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: not an EgoAERO policy checkpoint (format {CHECKPOINT_FORMAT} expected)")
    return state


def load_actor(path: Path, stage: str) -> tuple[ActorCritic, dict[str, Any]]:
    """The trained actor-critic (eval mode) of a `stage` ("tracking" / "residual") checkpoint, and its meta."""
    state = load_checkpoint(path)
    if state.get("meta", {}).get("stage") != stage:
        raise ValueError(f"{path}: not a {stage} policy (it says {state.get('meta', {}).get('stage')!r})")
    cfg = state["config"]
    model = ActorCritic(state["obs_dim"], state["act_dim"], tuple(cfg["hidden"]), cfg["init_log_std"])
    model.load_state_dict(state["model"])
    model.eval()
    return model, state["meta"]
