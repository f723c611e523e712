"""The configuration of a training run: :class:`TrainConfig`, its defaults and records.

What decides a run (algorithm, env kwargs, modes and a person's limits, network,
hyperparameters, pre-training, evaluation), written to ``run.json`` and ``model.json``
(:mod:`agents.training` runs it, :mod:`agents.training_eval` evaluates it), with the
library versions and the env's facts the record holds.
"""


import os
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.body import REACH, body_params
from agents.human_cost import HumanCost
from agents.limits import (
    DEFAULT_ARM_DAMPING_NS_PER_M,
    DEFAULT_DELAY_S,
    DEFAULT_FORCE_LIMIT_N,
    DEFAULT_FORCE_RATE_N_PER_S,
    Limits,
)
from agents.pretrain import PretrainConfig
from pvf_gym.control import ASSISTANCE_MODES

BODIES = ("human", "limits")
"""What stands between the policy and the wrist in a ``--modes`` run: ``human`` (the arm of
:mod:`agents.person` and the human cost, :class:`agents.body.HumanBody`) or ``limits`` (a
force command under :class:`agents.limits.HumanLimits` and the env's reward, which measures
progress along the task's guide)."""


def registered_scenes() -> list[str]:
    """Every registered scene's env id: ``Cupboard-v0`` and ``pvf_gym.SCENE_ENVS``."""
    return [pvf_gym.ENV_ID, *pvf_gym.SCENE_ENVS]

ALGOS = ("ppo", "sac")
RUN_FILE = "run.json"
CKPT_PREFIX = "ckpt"
EVAL_SEED_BASE = 10_000
"""Final-evaluation episodes use seeds EVAL_SEED_BASE + i: never the training seeds."""

DEFAULT_HPARAMS: dict[str, dict[str, Any]] = {
    # n_steps is per env: 2 envs x 1024 = 2048 transitions per update.
    "ppo": {
        "n_steps": 1024,
        "batch_size": 256,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
    },
    # One gradient step per two vector steps (2 × n_envs transitions) keeps SAC within
    # the time box on one shared core; small nets for the same reason.
    "sac": {
        "learning_rate": 1e-3,
        "buffer_size": 300_000,
        "learning_starts": 2_000,
        "batch_size": 256,
        "tau": 0.01,
        "gamma": 0.98,
        "train_freq": 2,
        "gradient_steps": 1,
    },
}
DEFAULT_NET = {"ppo": [64, 64], "sac": [128, 128]}


@dataclass
class TrainConfig:
    """Everything that decides a training run; recorded in ``run.json`` and ``model.json``."""

    algo: str
    assistance: str = "multi"
    timesteps: int = 500_000
    seed: int = 0
    out: str = "runs/train"
    n_envs: int = 2
    vec_env: str = "subproc"
    normalize: bool = True
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int = pvf_gym.MAX_EPISODE_STEPS
    net_arch: list[int] = field(default_factory=list)
    hparams: dict[str, Any] = field(default_factory=dict)
    checkpoint_freq: int = 50_000
    eval_freq: int = 25_000
    eval_episodes: int = 10
    final_eval_episodes: int = 20
    final_eval_modes: list[str] = field(default_factory=lambda: list(ASSISTANCE_MODES))
    progress_bar: bool = True
    modes: list[str] = field(default_factory=list)
    """Modes drawn per episode (and the task too) under a person's limits; [] = legacy."""
    force_limit_n: float = DEFAULT_FORCE_LIMIT_N
    delay_s: float = DEFAULT_DELAY_S
    force_rate_n_per_s: float = DEFAULT_FORCE_RATE_N_PER_S
    mode_weights: list[float] = field(default_factory=list)
    """Relative frequency of each of ``modes``; [] = uniform."""
    curve_episodes: int = 4
    """Episodes per task and mode at each learning-curve point (``eval_freq``)."""
    arm_damping_ns_per_m: float = DEFAULT_ARM_DAMPING_NS_PER_M
    pretrain_episodes: int = 0
    """Behaviour cloning of the route teacher first (:mod:`agents.pretrain`); 0 = none."""
    dagger_rounds: int = 2
    pretrain_noise: float = 0.1
    explore_std: float = 0.1
    """The exploration noise the fine-tuning starts from, after pretraining (action units)."""
    critic_warmup_steps: int = 0
    """Timesteps at the start during which only the critic learns (the actor is frozen)."""
    bc_weight: float = 0.0
    """λ of the imitation term kept in the actor's loss (:class:`~agents.pretrain.AnchoredOptimizer`)."""
    body: str = "human"
    """With ``modes``: :data:`BODIES`; ``human`` trains on every scene of ``env_ids``."""
    env_ids: list[str] = field(default_factory=list)
    """The scenes of a ``human`` body run, one per env copy in turn ([] = every registered)."""
    person: dict[str, float] = field(default_factory=dict)
    """The body's person parameters by name (:class:`agents.person.PersonParams`)."""
    cost: dict[str, float] = field(default_factory=dict)
    """Human cost weights given (:class:`agents.human_cost.HumanCost`; the rest default)."""
    reach: float = REACH
    """m per unit command of the body (:data:`agents.body.REACH`)."""
    wall_limit_s: float = 0.0
    """Stop learning after this many seconds of wall time (0 = no limit)."""

    @property
    def human(self) -> bool:
        """Whether this run trains a policy in a human body on the human cost."""
        return bool(self.modes) and self.body == "human"

    def human_cost(self) -> HumanCost:
        """The cost weights of a ``human`` run: the defaults for its person, ``cost`` replacing."""
        return HumanCost.defaults(body_params(**self.person), **self.cost)

    def __post_init__(self) -> None:
        if self.body not in BODIES:
            raise ValueError(f"unknown body {self.body!r}; valid: {', '.join(BODIES)}")
        if self.human:
            self._check_human()
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {ALGOS}")
        if self.assistance not in ASSISTANCE_MODES:
            raise ValueError(f"unknown assistance {self.assistance!r}; valid: {ASSISTANCE_MODES}")
        if self.vec_env not in ("subproc", "dummy", "native"):
            raise ValueError(f"unknown vec_env {self.vec_env!r}; valid: subproc, dummy, native")
        bad = [m for m in self.final_eval_modes + self.modes if m not in ASSISTANCE_MODES]
        if bad:
            raise ValueError(f"unknown modes {bad}; valid: {ASSISTANCE_MODES}")
        if self.modes:
            self.limits()  # validates the limits
        if self.pretrain_episodes < 0 or self.dagger_rounds < 0:
            raise ValueError(
                f"pretrain_episodes={self.pretrain_episodes} and dagger_rounds="
                f"{self.dagger_rounds} must be >= 0"
            )
        if self.pretrain_episodes and not self.modes:
            raise ValueError("pretraining needs --modes (the teacher acts under the limits)")
        if self.pretrain_episodes:
            self.pretrain_config()  # validates it
        if self.bc_weight and not self.pretrain_episodes:
            raise ValueError("--bc-weight needs --pretrain-episodes (the data it imitates)")
        if not self.bc_weight >= 0:
            raise ValueError(f"bc_weight={self.bc_weight!r} must be >= 0")
        if not (self.wall_limit_s >= 0 and np.isfinite(self.wall_limit_s)):
            raise ValueError(f"wall_limit_s={self.wall_limit_s!r} must be >= 0 seconds")
        if self.critic_warmup_steps < 0:
            raise ValueError(f"critic_warmup_steps={self.critic_warmup_steps} must be >= 0")
        if self.mode_weights and len(self.mode_weights) != len(self.modes):
            raise ValueError(f"mode_weights {self.mode_weights} must have one weight per mode")
        for name in ("timesteps", "n_envs", "max_episode_steps", "checkpoint_freq", "eval_freq"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be > 0")
        if not self.net_arch:
            self.net_arch = list(DEFAULT_NET[self.algo])
        self.hparams = {**DEFAULT_HPARAMS[self.algo], **self.hparams}

    def _check_human(self) -> None:
        """The human body's settings: scenes registered, person and cost valid, one copy per scene."""
        if not self.env_ids:
            self.env_ids = registered_scenes()
        known = registered_scenes()
        bad = [e for e in self.env_ids if e not in known]
        if bad:
            raise ValueError(f"unknown scenes {bad}; valid env ids: {', '.join(known)}")
        self.human_cost()  # validates the person and the weights
        if self.n_envs < len(self.env_ids):
            raise ValueError(
                f"n_envs={self.n_envs} < {len(self.env_ids)} scenes: every scene needs an env "
                "copy (--n-envs at least the number of --env-ids)"
            )
        if self.vec_env == "native":
            raise ValueError("--vec-env native needs --body limits (use subproc or dummy)")

    def limits(self) -> Limits | None:
        """The person's limits of a ``--modes`` run, or None for a legacy one-mode run."""
        if not self.modes:
            return None
        return Limits(
            self.force_limit_n, self.delay_s, self.force_rate_n_per_s, self.arm_damping_ns_per_m
        )

    def pretrain_config(self) -> PretrainConfig:
        """The imitation this run starts with (valid only with ``pretrain_episodes`` > 0)."""
        return PretrainConfig(
            self.pretrain_episodes, self.dagger_rounds, self.pretrain_noise,
            explore_std=self.explore_std,
        )  # fmt: skip

    def command(self) -> str:
        """The ``pvf train`` command line that reproduces this run, every option explicit."""
        mode_args = (
            ["--modes", ",".join(self.modes), "--force-limit", f"{self.force_limit_n:g}",
             "--delay", f"{self.delay_s:g}", "--force-rate", f"{self.force_rate_n_per_s:g}",
             "--arm-damping", f"{self.arm_damping_ns_per_m:g}",
             "--curve-episodes", str(self.curve_episodes)]
            + (["--mode-weights", ",".join(f"{w:g}" for w in self.mode_weights)]
               if self.mode_weights else [])
            if self.modes
            else ["--assistance", self.assistance]
        )  # fmt: skip
        if self.modes:
            mode_args += ["--body", self.body]
        if self.human:
            mode_args += ["--env-ids", ",".join(self.env_ids), "--reach", f"{self.reach:g}"]
            mode_args += [f"--{k.replace('_', '-')}={v!r}" for k, v in sorted(self.cost.items())]
            for key, value in sorted(self.person.items()):
                mode_args += ["--person", f"{key}={value!r}"]
        args = [
            "pvf", "train", "--algo", self.algo, *mode_args,
            "--timesteps", str(self.timesteps), "--seed", str(self.seed), "--out", self.out,
            "--n-envs", str(self.n_envs), "--vec-env", self.vec_env,
            "--normalize" if self.normalize else "--no-normalize",
            "--max-episode-steps", str(self.max_episode_steps),
            "--net-arch", ",".join(str(n) for n in self.net_arch),
            "--checkpoint-freq", str(self.checkpoint_freq), "--eval-freq", str(self.eval_freq),
            "--eval-episodes", str(self.eval_episodes),
            "--final-eval-episodes", str(self.final_eval_episodes),
            "--final-eval-modes", ",".join(self.final_eval_modes),
        ]  # fmt: skip
        if self.pretrain_episodes:
            args += [
                "--pretrain-episodes", str(self.pretrain_episodes),
                "--dagger-rounds", str(self.dagger_rounds),
                "--pretrain-noise", f"{self.pretrain_noise:g}",
                "--explore-std", f"{self.explore_std:g}",
            ]  # fmt: skip
        if self.critic_warmup_steps:
            args += ["--critic-warmup-steps", str(self.critic_warmup_steps)]
        if self.wall_limit_s:
            args += ["--wall-limit", f"{self.wall_limit_s:g}"]
        if self.bc_weight:
            args += ["--bc-weight", f"{self.bc_weight:g}"]
        for key, value in sorted(self.env_kwargs.items()):
            args += ["--env-kwarg", f"{key}={value!r}"]
        for key, value in sorted(self.hparams.items()):
            args += ["--hparam", f"{key}={value!r}"]
        if not self.progress_bar:
            args.append("--no-progress")
        return shlex.join(args)


def versions() -> dict[str, str]:
    """Versions of the libraries a trained model depends on."""
    import mujoco
    import stable_baselines3
    import torch

    return {
        "pvf_gym": pvf_gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gym.__version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
    }


def provenance() -> dict[str, Any]:
    """Where a training segment ran: the code's commit, torch's threads and the machine's cores.

    A learning curve depends on all three (the code, and torch's reductions, whose float
    sums change with the thread count), so a record without them may not be reproducible:
    the recorded ``ppo`` command did not reproduce its curve. ``commit`` is the checkout's
    HEAD, with ``+changes`` if ``pvf_gym`` or ``agents`` differ from it, or None outside
    a git checkout (an installed wheel).
    """
    import torch

    root = Path(pvf_gym.__file__).resolve().parent.parent
    commit: str | None = None
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, text=True,
                              capture_output=True, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                "pvf_gym", "agents"], cwd=root, text=True, capture_output=True,
                               check=True).stdout.strip()  # fmt: skip
        commit = f"{head}+changes" if dirty else head
    except (OSError, subprocess.CalledProcessError):
        commit = None
    return {"commit": commit, "torch_threads": torch.get_num_threads(), "cpu_count": os.cpu_count()}



def limits_meta(config: TrainConfig) -> dict[str, Any] | None:
    """The ``model.json`` ``limits`` record (with the env's dt and max_force), or None."""
    limits = config.limits()
    if limits is None:
        return None
    env = gym.make(pvf_gym.ENV_ID, **physics_kwargs(config))
    base = env.unwrapped
    record = {**limits.to_dict(), "dt": float(base.dt), "max_force": float(base.max_force)}
    record["delay_steps"] = limits.delay_steps(record["dt"])
    env.close()
    return record



def physics_kwargs(config: TrainConfig) -> dict[str, Any]:
    """The env kwargs that change the physics or the task (not the reward weights)."""
    return {
        k: v
        for k, v in config.env_kwargs.items()
        if k not in ("progress_weight", "success_bonus", "collision_penalty")
        and k not in ("contact_penalty", "effort_weight")
    }




def body_meta(config: TrainConfig) -> dict[str, Any]:
    """The ``model.json`` ``body`` record of a ``human`` run: the person, the reach, the cost,
    the scenes trained on (env ids and scene files) and the training env's ``max_force``."""
    from dataclasses import asdict

    from agents.body import scene_file

    files, max_forces = [], []
    for env_id in config.env_ids:
        env = gym.make(env_id, **physics_kwargs(config))
        files.append(scene_file(env.unwrapped.scene))
        max_forces.append(float(env.unwrapped.max_force))
        env.close()
    if len(set(max_forces)) != 1:
        raise ValueError(f"the scenes {config.env_ids} differ in max_force: {max_forces}")
    return {
        "person": asdict(body_params(**config.person)),
        "reach": float(config.reach),
        "cost": asdict(config.human_cost()),
        "env_ids": list(config.env_ids),
        "scenes": files,
        "max_force": max_forces[0],
    }
