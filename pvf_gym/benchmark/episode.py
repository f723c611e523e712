"""Run one episode of an operator in an env and keep what the measures need.

This drives the env only through the public Gymnasium API (``reset``/``step`` and the
documented ``info`` keys), as any user would, so it works on wrapped envs too. Besides
``info`` it reads the env's task names, ``dt``, ``success_tolerance`` and the placement
point of each task (the object's target), and the operator's ``intent`` where it has one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from pvf_gym.assist import DEFAULT_METHOD
from pvf_gym.benchmark.operator import Operator

FloatArray = NDArray[np.float64]
__all__ = ["EpisodeLog", "Operator", "run_episode"]


@dataclass
class EpisodeLog:
    """Per-step records of one episode, at the operator rate (one row per env step).

    Row 0 is the state after ``reset``; row t the state after step t.
    """

    task: str
    dt: float
    positions: FloatArray
    tracking_errors: FloatArray
    operator_forces: FloatArray
    assistance_forces: FloatArray
    probabilities: FloatArray
    guide_names: list[str]
    lyapunov: FloatArray
    n_collisions: int
    success: bool
    physics_error: bool
    returns: float
    weights: FloatArray
    """Applied weights ``info["guide_weights"]`` (T+1, N)."""
    object_distances: FloatArray
    """Distance of the object from the intended task's placement point after each step (T+1,)."""
    place_tolerance: float
    """The env's ``success_tolerance``: nearer than this, the object is at its place (m)."""
    intents: list[str] | None = None
    """The task the operator intends at each row (T+1), None: the episode's task throughout.
    Row 0 is the intent after ``operator.reset``, row t the one that chose step t's action."""
    method: str = DEFAULT_METHOD
    """The env's ``assistance_method`` (what "multi" ran)."""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        """Number of env steps taken."""
        return len(self.positions) - 1

    @property
    def duration(self) -> float:
        """Episode time in seconds."""
        return self.n_steps * self.dt

    def intended_indices(self) -> NDArray[np.int64]:
        """The intended guide's index at each row (T+1,); the task where no intent is logged."""
        intents = self.intents if self.intents is not None else [self.task] * len(self.positions)
        return np.array([guide_index(i, self.guide_names) for i in intents], dtype=np.int64)


def guide_index(intent: str, names: list[str]) -> int:
    """The index of the guide named ``intent``; a ValueError naming the valid ones if none."""
    if intent not in names:
        raise ValueError(f"operator intent {intent!r} is not a task of the env; valid: {names}")
    return names.index(intent)


def operator_intent(operator: Operator, task: str) -> str:
    """``operator.intent`` (a task name) where the operator has one and it is set, else ``task``.

    A person who changes their mind says so through ``intent``; the measures then judge
    the guides against what the person wants at that moment, not against the episode's task.
    """
    intent = getattr(operator, "intent", None)
    return task if intent is None else str(intent)


def method_name(env: Any) -> str:
    """The assistance method the (unwrapped) env's controller runs, e.g. ``"paper"``."""
    return str(env.controller.method.name)


def place_of(env: Any, task: str) -> FloatArray:
    """The placement point of ``task`` in the (unwrapped) env: where its object belongs, m."""
    return np.asarray(env.task_place(task), dtype=np.float64)


def run_episode(
    env: gym.Env[Any, Any],
    operator: Operator,
    seed: int | None = None,
    task: str | None = None,
) -> EpisodeLog:
    """Reset ``env`` (and ``operator``) with ``seed`` and run until terminated or truncated."""
    options = {"task": task} if task is not None else None
    obs, info = env.reset(seed=seed, options=options)
    operator.reset(seed=seed)
    unwrapped = env.unwrapped
    episode_task = str(info["task"])
    rows: list[dict[str, Any]] = [info]
    intents = [operator_intent(operator, episode_task)]
    total = 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        action = operator(obs, info)
        intents.append(operator_intent(operator, episode_task))
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        rows.append(info)
    columns = {key: np.array([r[key] for r in rows]) for key in LOGGED}
    return episode_log(unwrapped, episode_task, columns, rows[-1], total, intents)


LOGGED = ("ee_position", "tracking_error", "operator_force", "assistance_force",
          "guide_probabilities", "guide_weights", "lyapunov", "object_position")  # fmt: skip
"""The info keys the measures read at every step (:class:`EpisodeLog`'s arrays)."""


def episode_log(
    env: Any,
    task: str,
    columns: dict[str, NDArray[Any]],
    last: Any,
    returns: float,
    intents: list[str],
) -> EpisodeLog:
    """The :class:`EpisodeLog` of one episode, from its per-step ``columns`` (each key of
    :data:`LOGGED`, T+1 rows), the info ``last`` of its last step, its return and intents.

    The single env (:func:`run_episode`) and the benchmark's batches
    (:class:`~pvf_gym.benchmark.batch.EpisodeRecorder`) both build their logs here, so the
    two cannot drift apart. ``env`` is the unwrapped env (names, ``dt``, places, method).
    """
    places = {t: place_of(env, t) for t in dict.fromkeys(intents)}
    targets = np.array([places[i] for i in intents])
    return EpisodeLog(
        task=task,
        dt=float(env.dt),
        positions=columns["ee_position"],
        tracking_errors=columns["tracking_error"],
        operator_forces=columns["operator_force"],
        assistance_forces=columns["assistance_force"],
        probabilities=columns["guide_probabilities"],
        guide_names=list(getattr(env, "guide_names", [])),
        lyapunov=columns["lyapunov"],
        n_collisions=int(last["n_collisions"]),
        success=bool(last["success"]),
        physics_error=bool(last["physics_error"]),
        returns=returns,
        weights=columns["guide_weights"],
        object_distances=np.linalg.norm(columns["object_position"] - targets, axis=1),
        place_tolerance=float(env.config.limits.success_tolerance),
        intents=intents,
        method=method_name(env),
    )
