"""Operators learn the env from one value: EnvFacts, handed over by the one base class's bind."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

import pvf_gym
from agents import Person, ScriptedHuman, StraightPushOperator
from agents.trained import LimitedOperator, TrainedOperator
from pvf_gym.benchmark.operator import BoundOperator, EnvFacts, bind_operator


class Recorder(BoundOperator):
    """Keeps what ``on_bind`` was given."""

    seen: list[EnvFacts]

    def __init__(self) -> None:
        self.seen = []

    def on_bind(self, facts: EnvFacts) -> None:
        self.seen.append(facts)


def test_bind_operator_hands_over_the_envs_facts() -> None:
    env = gym.make("pvf_gym/CupboardThree-v0", max_force=25.0, frame_skip=5)
    base = env.unwrapped
    op = Recorder()
    bind_operator(op, env)
    (facts,) = op.seen
    assert op.facts is facts
    assert facts.max_force == 25.0 and facts.dt == base.scene.dt * 5
    assert facts.tasks == base.tasks == ("top", "middle", "bottom")
    for task in facts.tasks:
        np.testing.assert_array_equal(facts.goals[task], base.task_goal(task))
    assert facts.scene is base.scene
    op.bind(env)  # an env also works, read through env.unwrapped
    assert op.seen[1].max_force == 25.0 and op.seen[1].tasks == facts.tasks


def test_every_built_in_operator_binds_through_the_base_class() -> None:
    for cls in (Person, ScriptedHuman, StraightPushOperator, TrainedOperator, LimitedOperator):
        assert issubclass(cls, BoundOperator) and "bind" not in vars(cls), cls
    push = StraightPushOperator()
    bind_operator(push, gym.make(pvf_gym.ENV_ID, max_force=20.0))
    assert push.max_force == 20.0
