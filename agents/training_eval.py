"""Evaluating a training run: the learning curve per mode and the final evaluation.

Both drive the trained operator through the benchmark's own episodes
(:func:`pvf_gym.benchmark.run_episode`) on fixed seeds, never the training seeds:
:class:`ModeCurve` every ``eval_freq`` steps of a ``--modes`` run, :func:`evaluate` once at
the end (``model.json``).
"""


import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.trained import TrainedOperator, embodied, limited, write_json_atomic
from agents.training_config import (
    EVAL_SEED_BASE,
    TrainConfig,
    body_meta,
    limits_meta,
    physics_kwargs,
)
from pvf_gym.benchmark import run_episode
from pvf_gym.benchmark.operator import bind_operator

CURVE_FILE = "eval/modes.json"
"""The learning curve per mode: success at each ``eval_freq`` point."""


def read_curve(out: Path) -> list[dict[str, Any]] | None:
    """The learning curve written so far (``eval/modes.json``), or None."""
    path = out / CURVE_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def scenes_of(config: TrainConfig) -> list[str]:
    """The env ids a run is evaluated on: its training scenes (``Cupboard-v0`` if legacy)."""
    return list(config.env_ids) if config.human else [pvf_gym.ENV_ID]


def curve_point(operator: Any, config: TrainConfig, episodes: int) -> dict[str, float]:
    """Success rate per mode over ``episodes`` seeded episodes per task and scene (curve seeds).

    Seeds EVAL_SEED_BASE // 2 + i: fixed across the curve's points, distinct from the
    training and final-evaluation seeds. Pooled over the run's scenes; each scene's own
    rate under ``"<mode>@<env id>"``.
    """
    physics = physics_kwargs(config)
    point: dict[str, float] = {}
    pooled: dict[str, list[bool]] = {mode: [] for mode in config.modes}
    for env_id in scenes_of(config):
        for mode in config.modes:
            env = gym.make(env_id, assistance=mode, **physics)
            bind_operator(operator, env)
            wins = [
                run_episode(env, operator, seed=EVAL_SEED_BASE // 2 + i, task=task).success
                for task in env.unwrapped.tasks
                for i in range(episodes)
            ]
            env.close()
            pooled[mode] += wins
            if config.human:
                point[f"{mode}@{env_id}"] = float(np.mean(wins))
    return {**{mode: float(np.mean(w)) for mode, w in pooled.items()}, **point}


class ModeCurve:
    """The learning-curve callback of a ``--modes`` run: success per mode every N calls."""

    @staticmethod
    def make(config: TrainConfig, out: Path, every: int) -> Any:
        """The callback; appends to ``out/eval/modes.json`` and logs ``eval_<mode>/success``."""
        from stable_baselines3.common.callbacks import BaseCallback

        record = body_meta(config) if config.human else limits_meta(config)
        assert record is not None
        wrap = embodied if config.human else limited
        path = out / CURVE_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        curve: list[dict[str, Any]] = read_curve(out) or []

        class _Curve(BaseCallback):
            def _on_step(self) -> bool:
                if self.n_calls % every:
                    return True
                env = self.training_env
                mean = var = None
                if hasattr(env, "obs_rms"):
                    mean, var = env.obs_rms.mean.copy(), env.obs_rms.var.copy()
                policy = TrainedOperator(self.model, out.name, None, mean, var)
                point = curve_point(wrap(policy, record), config, config.curve_episodes)
                for mode, rate in point.items():
                    self.logger.record(f"eval_{mode}/success_rate", rate)
                curve.append({"timesteps": int(self.num_timesteps), "success": point})
                write_json_atomic(path, curve)  # type: ignore[arg-type]
                return True

        return _Curve()



def evaluate(operator: Any, config: TrainConfig) -> dict[str, Any]:
    """Success rate, mean time and collisions on fixed seeded episodes, per mode and task.

    The evaluation envs are the benchmark's: default reward weights are irrelevant here,
    but the episode length is the standard 500 steps (10 s) whatever the training used,
    and the env kwargs that change the physics or the task are kept.
    """
    physics = physics_kwargs(config)
    seeds = [EVAL_SEED_BASE + i for i in range(config.final_eval_episodes)]
    results: dict[str, Any] = {"seeds": seeds, "deterministic": True}
    scenes: dict[str, Any] = {}
    for env_id in scenes_of(config):
        scene: dict[str, Any] = {}
        for mode in config.final_eval_modes:
            env = gym.make(env_id, assistance=mode, **physics)
            bind_operator(operator, env)
            scene[mode] = {}
            for task in env.unwrapped.tasks:
                logs = [run_episode(env, operator, seed=s, task=task) for s in seeds]
                scene[mode][task] = summarize(logs)
            env.close()
        scenes[env_id] = scene
    if not config.human:
        return {**results, **scenes[pvf_gym.ENV_ID]}
    return {**results, "scenes": scenes}


def summarize(logs: list[Any]) -> dict[str, float | int | None]:
    """The evaluation numbers of a list of :class:`~pvf_gym.benchmark.EpisodeLog`.

    ``mean_time_success_s`` is None (JSON null, not NaN) when no episode succeeded.
    """
    successes = [log for log in logs if log.success]
    return {
        "episodes": len(logs),
        "success_rate": len(successes) / len(logs),
        "mean_time_s": float(np.mean([log.duration for log in logs])),
        "mean_time_success_s": float(np.mean([log.duration for log in successes]))
        if successes
        else None,
        "mean_collisions": float(np.mean([log.n_collisions for log in logs])),
        "mean_tracking_error_m": float(np.mean([log.tracking_errors.mean() for log in logs])),
    }
