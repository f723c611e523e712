"""Kinesthetic teaching in simulation: a scripted teacher demonstrates each shelf.

As in the paper (Section VI.A), the teacher moves the robot in zero-gravity mode: the
env runs with ``assistance="none"`` (gravity compensation only). The teacher is a
scripted human (:mod:`agents.human`) whose parameters vary from demo to demo, as one
person's would (speed, timing, small spatial deviations), and each demo starts from a
slightly different arm pose. The wrist is logged at the control rate, 500 Hz: the env
runs with ``frame_skip=1`` so every physics step is an env step.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import pvf_gym
from agents.human import HumanParams, ScriptedHuman
from pvf_gym.guides import DemoSet, SplineGuides
from pvf_gym.scene import CupboardScene

FloatArray = NDArray[np.float64]

TEACHER_RANGES: dict[str, tuple[float, float]] = {
    "speed": (0.15, 0.25),
    "precision": (0.003, 0.008),
    "stiffness": (350.0, 550.0),
    "damping": (45.0, 65.0),
    "reaction_delay": (0.10, 0.20),
    "tremor_amplitude": (0.1, 0.4),
    "tremor_frequency": (8.0, 12.0),
    "motor_noise": (0.1, 0.4),
    "force_limit": (25.0, 35.0),
}
"""A careful teacher: slower, more precise and better damped than the benchmark population
(so the demos settle on the goal instead of overshooting it, as a teacher would)."""

START_NOISE = 0.02
"""Joint noise at the start of each demo, rad (about ±2 cm at the wrist)."""


class DemonstrationError(RuntimeError):
    """The demonstrators failed one task of the scene too often to give its demos.

    A property of the scene (a goal they cannot reach cleanly), not a bug: ``pvf demos
    record`` reports it in one line, and the generated scenes draw another layout.
    """


def scene_task_guides(xml_file: str | os.PathLike[str] | None = None) -> SplineGuides:
    """Straight rails from the home wrist position to each of the scene's goal sites.

    A scene without learned guides yet still defines its tasks by its ``goal_<task>`` sites,
    but the env's tasks are its guides. These placeholder rails, named after the scene's
    tasks, make them the env's tasks; in "none" mode, where the teacher demonstrates, they
    exert no force.
    """
    scene = CupboardScene(xml_file)
    if not scene.tasks:
        raise ValueError(f"{scene.xml_path} defines no tasks (no goal_<task> sites) to demonstrate")
    start = scene.wrist_position.copy()
    rails = [np.array([start, scene.goal_position(t)]) for t in scene.tasks]
    return SplineGuides(rails, [0.03] * len(rails), list(scene.tasks), source=str(scene.xml_path))


def clean_demo(env: Any, operator: Any, task: str, seed: int) -> FloatArray | None:
    """One demonstration of ``task``: the wrist positions after reset and each step, (T+1, 3).

    None when it is not clean (the object was not placed, or the cupboard was bumped): a
    demo that collided or failed teaches the learner a path nobody should follow.
    """
    obs, info = env.reset(seed=seed, options={"task": task})
    operator.reset(seed=seed)
    positions = [info["ee_position"]]
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(operator(obs, info))
        positions.append(info["ee_position"])
    return np.array(positions) if info["success"] and info["n_collisions"] == 0 else None


def demo_tasks(env: Any, tasks: tuple[str, ...] | None) -> tuple[str, ...]:
    """The tasks to demonstrate: ``tasks``, or all of the env's; a ValueError names unknown ones."""
    chosen = tuple(env.unwrapped.tasks) if tasks is None else tuple(tasks)
    unknown = [t for t in chosen if t not in env.unwrapped.tasks]
    if unknown:
        raise ValueError(f"unknown tasks {unknown}; the scene's tasks: {env.unwrapped.tasks}")
    return chosen


def demo_set(
    env: Any, trajectories: list[FloatArray], labels: list[str], meta: dict[str, Any]
) -> DemoSet:
    """The recorded demos as a :class:`DemoSet` at the env's rate, ``meta`` with the scene."""
    dt = float(env.unwrapped.dt)
    return DemoSet(
        trajectories=trajectories,
        times=[np.arange(len(t)) * dt for t in trajectories],
        dt=dt,
        tasks=labels,
        meta={**meta, "assistance": "none", "rate_hz": round(1.0 / dt),
              "scene": str(env.unwrapped.scene.xml_path.name)},
    )  # fmt: skip


def record_demonstrations(
    per_task: int = 10,
    seed: int = 0,
    tasks: tuple[str, ...] | None = None,
    xml_file: str | os.PathLike[str] | None = None,
) -> DemoSet:
    """Record ``per_task`` demonstrations of each task of the scene; only clean ones are kept.

    ``tasks`` defaults to all the scene's tasks (its ``goal_<task>`` sites), ``xml_file`` to
    the shipped scene. A demo that fails (the teacher bumped the cupboard and never placed
    the object) is replaced by another attempt with a new seed, so the set always has
    ``per_task`` clean demos per task; at most 5 × ``per_task`` attempts per task are made.
    """
    if per_task < 1:
        raise ValueError(f"per_task={per_task} must be >= 1")
    rng = np.random.default_rng(seed)
    guides = scene_task_guides(xml_file)
    env = gym.make(
        pvf_gym.ENV_ID, assistance="none", frame_skip=1, reset_noise_scale=START_NOISE,
        max_episode_steps=5000, xml_file=xml_file, guides=guides,
    )  # fmt: skip
    tasks = demo_tasks(env, tasks)
    dt = float(env.unwrapped.dt)
    trajectories, labels = [], []
    for task in tasks:
        kept = attempts = 0
        while kept < per_task:
            attempts += 1
            if attempts > 5 * per_task:
                raise DemonstrationError(f"the teacher failed too often on task {task!r}")
            params = HumanParams(**{k: float(rng.uniform(*r)) for k, r in TEACHER_RANGES.items()})
            teacher = ScriptedHuman(params, dt=dt, name="teacher")
            demo = clean_demo(env, teacher, task, int(rng.integers(2**31)))
            if demo is not None:
                trajectories.append(demo)
                labels.append(task)
                kept += 1
    env.close()
    return demo_set(env, trajectories, labels, {"recorded_by": "agents.teacher.record_demonstrations",
                                                "seed": seed, "per_task": per_task})  # fmt: skip
