"""How a person meets a pull away from their way: by hand, and in the step.

* :func:`heading`: the planned velocity's direction, the goal's while the plan rests;
* :func:`agreement_with`: the cosine of the pull with it, 0 with no pull;
* :func:`cocontraction_force`: (c − 1) K_h max(−a, 0) ((x_plan − x)·û) û;
* the step: against a pull straight back from the goal the arm is c K_h stiff along it and
  may push past ``comfort_force`` up to ``strength``; across the pull and with no pull it is
  the plain impedance, capped at ``comfort_force``;
* parameters are drawn by name: each one is its own stream's draw.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.person import (
    DRAW_RANGES,
    PARAM_NAMES,
    agreement_with,
    cocontraction_force,
    draw_params,
    heading,
    make_person,
    param_stream,
)
from pvf_gym.conventions import OBS_FORCE, OBS_GOAL, OBS_SIZE, OBS_WRIST

MAX_FORCE = 150.0  # the env default: above the person's 100 N strength


def test_heading_and_agreement_by_hand() -> None:
    wrist, goal = np.zeros(3), np.array([0.0, 0.3, 0.4])
    np.testing.assert_allclose(heading(np.array([0.2, 0.0, 0.0]), wrist, goal), [1, 0, 0])
    np.testing.assert_allclose(heading(np.zeros(3), wrist, goal), [0, 0.6, 0.8])  # at rest
    h = np.array([1.0, 0.0, 0.0])
    assert agreement_with(np.array([-3.0, 4.0, 0.0]), h) == pytest.approx(-0.6)
    assert agreement_with(np.zeros(3), h) == 0.0


def test_cocontraction_force_by_hand() -> None:
    x_plan, x = np.array([0.0, 0.0, 0.0]), np.array([0.0, -0.02, 0.01])
    felt = np.array([0.0, -10.0, 0.0])  # pulls along -y
    # a = -0.5: the stiffness along -y rises by (c - 1) * 0.5 = 1: 500 N/m more, on 2 cm
    f = cocontraction_force(500.0, 3.0, felt, np.float64(-0.5), x_plan, x)
    np.testing.assert_allclose(f, [0.0, 500.0 * 0.02, 0.0])
    assert np.all(cocontraction_force(500.0, 3.0, felt, np.float64(0.2), x_plan, x) == 0.0)
    assert np.all(cocontraction_force(500.0, 1.0, felt, np.float64(-1.0), x_plan, x) == 0.0)


def person_obs(x: Any, goal: Any, felt: Any) -> Any:
    obs = np.zeros(OBS_SIZE, dtype=np.float32)
    obs[OBS_WRIST], obs[OBS_GOAL], obs[OBS_FORCE] = x, goal, felt
    obs[9:12] = np.asarray(goal) - np.asarray(x)
    return obs


@pytest.fixture(scope="module")
def env() -> Any:
    e = gym.make(pvf_gym.ENV_ID, assistance="none", max_force=MAX_FORCE)
    yield e
    e.close()


@pytest.mark.parametrize(("pull", "stiff"), [(37.5, 2.5), (0.0, 1.0)])
def test_the_arm_stiffens_against_a_pull_away_from_the_goal(
    env: Any, pull: float, stiff: float
) -> None:
    """A pull of 37.5 N straight away from the goal (the plan still at rest) makes the arm
    2.5 K_h stiff along it, and its force passes the 20 N comfort cap; with no pull the arm
    is K_h stiff and capped at 20 N."""
    person = make_person(seed=4, arm_stiffness=400.0, delay=0.1, signal_noise=0.0,
                         reliance=0.0, cocontraction=2.5, comfort_force=20.0,
                         strength=100.0)  # fmt: skip
    person.bind(env)
    person.reset(seed=0)
    goal = env.unwrapped.task_goal("upper")
    x0 = np.array([0.625, -0.375, 0.375])
    person(person_obs(x0, goal, (0.0, 0.0, 0.0)), {"task": "upper"})  # the plan starts at x0
    pulled = x0 + [0.0, -0.0625, 0.0]  # the wrist drawn 6.25 cm along -y (exact in float32)
    away = -(goal - pulled) / np.linalg.norm(goal - pulled)
    felt = (pull / MAX_FORCE * away).astype(np.float32)
    for _ in range(6):  # the pull is seen a delay (5 steps) late; the plan barely moves
        action = person(person_obs(pulled, goal, felt), {"task": "upper"})
    spring = 400.0 * (x0 - pulled)  # 25 N along +y
    expected = spring * 20.0 / 25.0 + (stiff - 1.0) * 400.0 * ((x0 - pulled) @ away) * away
    np.testing.assert_allclose(action * MAX_FORCE, expected, rtol=1e-3, atol=0.05)
    assert np.linalg.norm(expected) > 20.0 if stiff > 1.0 else True


def test_parameters_are_drawn_by_name() -> None:
    rng = np.random.default_rng(9)
    params = draw_params(rng, None, DRAW_RANGES)
    root = int(np.random.default_rng(9).integers(2**63))
    for name in PARAM_NAMES:
        lo, hi = DRAW_RANGES[name]
        assert getattr(params, name) == param_stream(root, name).uniform(lo, hi)
    assert param_stream(root, "reliance").uniform() != param_stream(root, "speed").uniform()


def test_co_contraction_holds_a_person_s_way_against_a_guide_that_leads_elsewhere() -> None:
    """The lower shelf's guide (single, p = 1) pulls people bound for the upper shelf: each of
    the first four default users with their drawn co-contraction (1.8-2.5) holds the wrist
    farther off it than the same person with none (c = 1), on the same seeds (6.8-8.3 cm
    against 3.6-5.4 cm when written). Whether that frees them in "multi" is no longer a
    test of it: a person carried elsewhere goes back to the start and tries again
    (``tests/test_person_retreat.py``), with or without co-contraction."""
    from dataclasses import replace

    from agents.person import Person, make_people

    env = gym.make(pvf_gym.ENV_ID, assistance="single")
    for person in make_people(4):
        assert person.params.cocontraction > 1.5
        farthest = {}
        for label in ("drawn", "none"):
            if label == "none":
                person = Person(replace(person.params, cocontraction=1.0), habit=person.habit,
                                name=person.name)  # fmt: skip
            person.bind(env)
            off = []
            for seed in (1, 2):
                obs, info = env.reset(seed=seed, options={"task": "lower"})
                person.reset(seed)
                terminated = truncated = False
                worst = 0.0
                while not (terminated or truncated):
                    action = person(obs, {**info, "task": "upper"})
                    obs, _, terminated, truncated, info = env.step(action)
                    worst = max(worst, float(info["tracking_error"]))
                off.append(worst)
            farthest[label] = float(np.mean(off))
        assert farthest["drawn"] > farthest["none"] + 0.01, (person.name, farthest)
    env.close()
