"""Behaviour cloning of the route teacher, the start of a ``pvf train --pretrain-episodes`` run.

Why: under a person's limits, PPO and SAC from scratch learn the guided modes but not
the unguided one (see :mod:`agents.route`). Starting the policy from an imitation of a
teacher that knows the route, then fine-tuning with the RL algorithm on the env's reward,
is the standard remedy (e.g. Rajeswaran et al., RSS 2018, "DAPG"; Ross, Gordon & Bagnell,
AISTATS 2011, "DAgger", for the data collection).

The steps, all on the training env (:class:`~agents.limits.HumanLimits`: modes and tasks
drawn per episode, the policy's delayed observations):

1. **Collect** (:func:`collect`): the teacher drives, its commands perturbed by Gaussian
   noise so the data also covers states off the route (the noise-injection idea of DART,
   Laskey et al., CoRL 2017); every visited observation is labelled with the teacher's
   clean command.
2. **Fit** (:func:`fit`): the policy's mean action regressed on the labels (mean squared
   error, Adam) on observations normalised by the data's own mean and variance, which
   become the run's ``VecNormalize`` statistics; the exploration noise is set to
   ``explore_std``.
3. **DAgger rounds**: the fitted policy drives, the teacher labels where it goes, the
   data is aggregated and the policy refitted, so it learns to recover from its own
   mistakes.

The transitions the teacher drove (observation, command, reward, next observation) are
kept, so SAC can start with them in its replay buffer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Policy = Callable[[NDArray[np.float32]], NDArray[np.float32]]


@dataclass
class Demonstrations:
    """Observations as the policy sees them, the teacher's labels and the driven transitions."""

    obs: NDArray[np.float32]
    labels: NDArray[np.float32]
    actions: NDArray[np.float32]
    rewards: NDArray[np.float32]
    next_obs: NDArray[np.float32]
    dones: NDArray[np.bool_]
    successes: list[bool]

    @classmethod
    def empty(cls) -> Demonstrations:
        """No data yet (for aggregation)."""
        z3 = np.zeros((0, 3), np.float32)
        z15 = np.zeros((0, 15), np.float32)
        return cls(z15, z3, z3, np.zeros(0, np.float32), z15, np.zeros(0, bool), [])

    def __add__(self, other: Demonstrations) -> Demonstrations:
        return Demonstrations(
            np.concatenate([self.obs, other.obs]),
            np.concatenate([self.labels, other.labels]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([self.rewards, other.rewards]),
            np.concatenate([self.next_obs, other.next_obs]),
            np.concatenate([self.dones, other.dones]),
            self.successes + other.successes,
        )

    @property
    def success_rate(self) -> float:
        """Share of the collected episodes that ended in success."""
        return float(np.mean(self.successes)) if self.successes else float("nan")


def collect(
    env: Any,
    teacher: Policy,
    episodes: int,
    seed: int,
    driver: Policy | None = None,
    noise: float = 0.0,
) -> Demonstrations:
    """``episodes`` episodes of ``env``; every observation labelled with ``teacher``'s command.

    ``driver`` (default: the teacher) chooses the executed command, plus Gaussian noise of
    s.d. ``noise`` per component; episode i is reset with seed ``seed + i``.
    """
    rng = np.random.default_rng(seed)
    obs_l, lab_l, act_l, rew_l, nxt_l, done_l, wins = [], [], [], [], [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = False
        success = False
        while not done:
            label = teacher(obs)
            action = label if driver is None else driver(obs)
            if noise > 0:
                action = action + rng.normal(0.0, noise, 3).astype(np.float32)
            action = np.clip(action, -1.0, 1.0).astype(np.float32)
            nxt, reward, terminated, truncated, info = env.step(action)
            obs_l.append(obs)
            lab_l.append(label)
            act_l.append(action)
            rew_l.append(reward)
            nxt_l.append(nxt)
            done_l.append(terminated)
            done = terminated or truncated
            success = bool(info["success"])
            obs = nxt
        wins.append(success)
    return Demonstrations(
        np.array(obs_l, np.float32), np.array(lab_l, np.float32), np.array(act_l, np.float32),
        np.array(rew_l, np.float32), np.array(nxt_l, np.float32), np.array(done_l, bool), wins,
    )  # fmt: skip


def obs_stats(demos: Demonstrations) -> tuple[FloatArray, FloatArray]:
    """Mean and variance of the observations (the run's initial ``VecNormalize`` statistics)."""
    obs = demos.obs.astype(np.float64)
    return obs.mean(axis=0), obs.var(axis=0)


def normalize(
    obs: NDArray[Any], mean: FloatArray, var: FloatArray, clip: float = 10.0, eps: float = 1e-8
) -> NDArray[np.float32]:
    """``VecNormalize``'s observation formula; mean 0 and variance 1 leave ``obs`` as it is."""
    if not mean.any() and (var == 1.0).all():
        return np.asarray(obs, np.float32)
    return np.clip((obs - mean) / np.sqrt(var + eps), -clip, clip).astype(np.float32)


def fit(
    model: Any,
    algo: str,
    obs: NDArray[np.float32],
    labels: NDArray[np.float32],
    epochs: int = 40,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    explore_std: float = 0.1,
    seed: int = 0,
) -> float:
    """Regress ``model``'s mean action on ``labels`` for normalised ``obs``; the last loss.

    PPO: the Gaussian's mean (the env clips it to the box), and its state-independent
    log-std set to log(``explore_std``). SAC: the squashed mean tanh(μ), on labels kept
    inside ±0.98 (tanh never reaches 1), and its state-dependent log-std pulled toward
    log(``explore_std``) by a second squared error.
    """
    import torch

    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(obs, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)
    if algo == "sac":
        y = y.clamp(-0.98, 0.98)
        params = list(model.actor.parameters())
    else:
        params = list(model.policy.mlp_extractor.policy_net.parameters())
        params += list(model.policy.action_net.parameters())
    optimizer = torch.optim.Adam(params, lr=learning_rate)
    target_log_std = float(np.log(explore_std))
    loss = torch.zeros(())
    for _ in range(epochs):
        order = torch.randperm(len(x), generator=gen)
        for start in range(0, len(x), batch_size):
            idx = order[start : start + batch_size]
            loss = imitation_loss(model, algo, x[idx], y[idx], target_log_std)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    if algo == "ppo":
        with torch.no_grad():
            model.policy.log_std.fill_(target_log_std)
    return float(loss.detach())


def imitation_loss(
    model: Any, algo: str, x: Any, y: Any, target_log_std: float | None = None
) -> Any:
    """Mean squared error of the policy's mean action (SAC: squashed) against labels ``y``.

    With ``target_log_std``, SAC's state-dependent log-std is also pulled toward it.
    """
    import torch

    if algo == "sac":
        mean, log_std, _ = model.actor.get_action_dist_params(x)
        loss = torch.mean((torch.tanh(mean) - y) ** 2)
        if target_log_std is not None:
            loss = loss + 0.01 * torch.mean((log_std - target_log_std) ** 2)
        return loss
    mean = model.policy.get_distribution(x).distribution.mean
    return torch.mean((mean - y) ** 2)


class AnchoredOptimizer:
    """The actor's optimizer, with a behaviour-cloning term added before every step.

    Why: fine-tuning SAC from the cloned policy, its actor followed the gradient of a
    critic that had seen almost only the teacher's actions, and the placement success
    fell from 100 % to 0 % within 10k steps after the critic's warm-up, twice
    (learning rates 3e-4 and 1e-4). Adding λ · MSE(π(s), a_teacher(s)) on a batch of the
    imitation data to the actor's loss, as TD3+BC does (Fujimoto & Gu, NeurIPS 2021),
    keeps the policy near the teacher where the critic knows little and lets the critic's
    gradient move it where it does.

    It wraps the optimizer SB3 built (``model.actor.optimizer``): SB3 calls
    ``zero_grad``, backpropagates its own actor loss, then calls ``step``, where the
    imitation gradient is added; ``param_groups`` and the state dict are the wrapped
    optimizer's, so SB3's learning-rate schedule and checkpoints work unchanged.
    ``normalize`` maps raw observations to what the policy sees now (the run's live
    ``VecNormalize`` statistics).
    """

    def __init__(
        self,
        inner: Any,
        model: Any,
        algo: str,
        obs: NDArray[np.float32],
        labels: NDArray[np.float32],
        weight: float,
        normalize_obs: Callable[[NDArray[np.float32]], NDArray[np.float32]],
        batch_size: int = 256,
        seed: int = 0,
    ) -> None:
        import torch

        self.inner, self.model, self.algo = inner, model, algo
        self.obs, self.weight, self.normalize_obs = obs, float(weight), normalize_obs
        self.labels = torch.as_tensor(labels.clip(-0.98, 0.98) if algo == "sac" else labels)
        self.batch_size = int(batch_size)
        self._rng = np.random.default_rng(seed)
        self.last_loss = float("nan")

    @property
    def param_groups(self) -> Any:
        """The wrapped optimizer's groups (SB3 sets their learning rate)."""
        return self.inner.param_groups

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Clear the gradients, as the wrapped optimizer does."""
        self.inner.zero_grad(set_to_none=set_to_none)

    def step(self, closure: Any = None) -> Any:
        """Add the imitation term's gradient, then take the wrapped optimizer's step."""
        import torch

        idx = self._rng.integers(0, len(self.obs), self.batch_size)
        x = torch.as_tensor(self.normalize_obs(self.obs[idx]), dtype=torch.float32)
        loss = self.weight * imitation_loss(self.model, self.algo, x, self.labels[idx])
        if loss.requires_grad:  # not while the critic warms up with the actor frozen
            loss.backward()
        self.last_loss = float(loss.detach())
        return self.inner.step(closure)

    def state_dict(self) -> dict[str, Any]:
        """The wrapped optimizer's state (what a checkpoint stores)."""
        return self.inner.state_dict()  # type: ignore[no-any-return]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore the wrapped optimizer's state."""
        self.inner.load_state_dict(state)


def actor_parameters(model: Any, algo: str) -> list[Any]:
    """The parameters that choose actions (frozen while the critic warms up)."""
    if algo == "sac":
        return list(model.actor.parameters())
    policy = model.policy
    return [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
    ]


@dataclass(frozen=True)
class PretrainConfig:
    """How much imitation a run starts with (the ``pvf train --pretrain-*`` flags)."""

    episodes: int = 60
    """Teacher-driven episodes, and learner-driven episodes per DAgger round."""
    dagger_rounds: int = 2
    noise: float = 0.1
    """S.d. of the noise on the teacher's commands while it drives, in action units."""
    epochs: int = 40
    explore_std: float = 0.1

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.dagger_rounds < 0 or self.epochs < 1:
            raise ValueError(
                f"pretrain episodes={self.episodes} (>= 1), dagger_rounds={self.dagger_rounds}"
                f" (>= 0) and epochs={self.epochs} (>= 1) out of range"
            )
        if not (self.noise >= 0 and self.explore_std > 0):
            raise ValueError(f"noise={self.noise} must be >= 0 and explore_std > 0")


def pretrain(
    model: Any,
    algo: str,
    env: Any,
    teacher: Policy,
    config: PretrainConfig,
    seed: int,
    normalize_obs: bool = True,
) -> tuple[Demonstrations, Demonstrations, FloatArray, FloatArray, dict[str, Any]]:
    """Steps 1-3 of the module docstring on ``env``; the data, statistics and a record.

    Returns the teacher-driven demonstrations (for SAC's replay buffer), all the labelled
    data of every round (for :class:`AnchoredOptimizer`), the observation
    mean and variance the policy was fitted with (the data's own with ``normalize_obs``,
    else 0 and 1: a run without ``VecNormalize`` feeds the policy raw observations), and
    a JSON-ready record of the rounds (samples, loss, and the success of whoever drove
    each round).
    """
    import time

    start = time.time()
    driven = collect(env, teacher, config.episodes, seed, noise=config.noise)
    data = driven
    mean, var = obs_stats(driven)
    if not normalize_obs:
        mean, var = np.zeros_like(mean), np.ones_like(var)
    rounds: list[dict[str, Any]] = []

    def refit(round_seed: int) -> float:
        return fit(model, algo, normalize(data.obs, mean, var), data.labels, config.epochs,
                   explore_std=config.explore_std, seed=round_seed)  # fmt: skip

    loss = refit(seed)
    rounds.append({"driver": "teacher", "episodes": config.episodes, "noise": config.noise,
                   "success": driven.success_rate, "samples": len(data.obs), "loss": loss})  # fmt: skip

    def learner(obs: NDArray[np.float32]) -> NDArray[np.float32]:
        action, _ = model.predict(normalize(obs, mean, var), deterministic=True)
        return np.asarray(action, np.float32)

    for r in range(config.dagger_rounds):
        round_seed = seed + (r + 1) * 100_000
        visited = collect(env, teacher, config.episodes, round_seed, driver=learner)
        data = data + visited
        loss = refit(round_seed)
        rounds.append({"driver": "policy", "episodes": config.episodes, "noise": 0.0,
                       "success": visited.success_rate, "samples": len(data.obs),
                       "loss": loss})  # fmt: skip
    record = {
        "teacher": "agents.route.RouteTeacher",
        **{k: getattr(config, k) for k in ("episodes", "dagger_rounds", "noise", "epochs")},
        "explore_std": config.explore_std,
        "rounds": rounds,
        "wall_time_s": round(time.time() - start, 1),
    }
    return driven, data, mean, var, record
