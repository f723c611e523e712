"""Kinesthetic teaching in simulation: people of the benchmark's own model demonstrate each task.

As in the paper (Section VI.A: "each task is performed multiple times by the user through
kinesthetic teaching, i.e. the user holds the end-effector of the robot and guides it in
zero-gravity mode"), the demonstrators move the robot with ``assistance="none"`` (gravity
compensation only). They are people of :mod:`agents.person`, drawn from the same model and
the same calibrated ranges as the benchmark's users but with their own seed, each
intending the demonstrated task from the start (no change of mind). Guides learned from
them are where people of this model go, not where a scripted teacher did
(:mod:`agents.teacher`): every shipped scene's demos and guides are theirs
(``scripts/make_scene_guides.py --out-dir assets``).

Several people demonstrate, :data:`DEMOS_PER_PERSON` demos each per task, rather than one
person all of them: the benchmark's users are a population, and a guide learned from one
person's habit would be a tube around that habit, not around the population's routes (the
paper does not say who demonstrated; its four users shared the guides). A guide's tube is
the spread of its demos, so :data:`DEMOS_PER_TASK` demos come from 20 people: with 5 (10
demos a task), the shipped cupboard's lower guide was as wide as one demonstrator's two
straying demos made it, 4.3 cm leave-one-out RMSE against the upper guide's 2.3.

The wrist is logged at the env's operator rate (50 Hz), the rate the people act at in the
benchmark; the learner resamples every demo (:mod:`pvf_gym.guides.learn`). Each demo is
labelled with its task, as a demonstrator says what they show (``pvf guides learn
--by-task``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.person import Range, make_person
from agents.teacher import (
    START_NOISE,
    DemonstrationError,
    clean_demo,
    demo_set,
    demo_tasks,
    scene_task_guides,
)
from pvf_gym.guides import DemoSet, GuideLibrary
from pvf_gym.guides.learn import learn_library

DEMOS_PER_PERSON = 2
"""Demonstrations each person gives of each task (see the module docstring)."""
DEMOS_PER_TASK = 40
"""Demonstrations of each task a scene's guides are learned from: 20 people × 2 (see the
module docstring)."""
DEMONSTRATOR_SEED = 7001
"""Seed of the demonstrators' population, apart from the benchmark users' (``--seed 0``)
and the calibration's (12345), so no demonstrator is a user."""


def record_demonstrations(
    per_task: int = DEMOS_PER_TASK,
    seed: int = DEMONSTRATOR_SEED,
    tasks: tuple[str, ...] | None = None,
    xml_file: str | os.PathLike[str] | None = None,
    per_person: int = DEMOS_PER_PERSON,
    ranges: Mapping[str, Range] | None = None,
) -> DemoSet:
    """Record ``per_task`` demonstrations of each task of the scene; only clean ones are kept.

    Demonstrator j is ``make_person(seed=[seed, j], change_of_mind=0)``; each gives
    ``per_person`` demos of every task (the last may give fewer), so ``per_task`` demos come
    from ceil(per_task / per_person) people. ``tasks`` defaults to all the scene's tasks
    (its ``goal_<task>`` sites), ``xml_file`` to the shipped scene. A demo that fails (the
    person bumped the cupboard or did not place the object) is replaced by another attempt
    of the same person with a new episode seed; at most 5 × ``per_task`` attempts per task.
    ``ranges``: the draw ranges of the demonstrators (default: the shipped population's),
    so that a calibration that changes the users' ranges re-teaches the guides with them.
    """
    if per_task < 1:
        raise ValueError(f"per_task={per_task} must be >= 1")
    if per_person < 1:
        raise ValueError(f"per_person={per_person} must be >= 1")
    guides = scene_task_guides(xml_file)
    env = gym.make(
        pvf_gym.ENV_ID, assistance="none", reset_noise_scale=START_NOISE,
        xml_file=xml_file, guides=guides,
    )  # fmt: skip
    tasks = demo_tasks(env, tasks)
    trajectories, labels, who = [], [], []
    for t_index, task in enumerate(tasks):
        rng = np.random.default_rng([seed, t_index])
        kept = attempts = 0
        while kept < per_task:
            attempts += 1
            if attempts > 5 * per_task:
                raise DemonstrationError(
                    f"the demonstrators failed too often on task {task!r} (more than "
                    f"{5 * per_task} attempts for {per_task} clean demos)"
                )
            person_index = kept // per_person
            person = make_person(seed=[seed, person_index], env=env, change_of_mind=0.0,
                                 name=f"demonstrator{person_index}", ranges=ranges)  # fmt: skip
            demo = clean_demo(env, person, task, int(rng.integers(2**31)))
            if demo is not None:
                trajectories.append(demo)
                labels.append(task)
                who.append(person.name)
                kept += 1
    env.close()
    return demo_set(env, trajectories, labels,
                    {"recorded_by": "agents.demonstrators.record_demonstrations", "seed": seed,
                     "per_task": per_task, "per_person": per_person, "demonstrators": who})  # fmt: skip


def task_guides(demos: DemoSet, seed: int = 0) -> GuideLibrary:
    """One guide per task of ``demos``, learned as ``pvf guides learn --by-task`` learns them.

    The demonstrators say which task each demo shows, so the guides are named by it and no
    clustering is needed (the fork's routes share most of their way).
    """
    if demos.tasks is None:
        raise ValueError("task_guides: the demo set labels no demo with its task")
    library, _ = learn_library(demos.trajectories, seed=seed, tasks=list(demos.tasks))
    return library
