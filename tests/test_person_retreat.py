"""A guided person carried away from their way goes back to the start and tries again.

* :meth:`Person._carried` by hand: only the hand's offset across the plan's motion counts,
  only while the plan moves, only in a guided episode.
* In the env: a person bound for the upper shelf in "single" with the lower shelf's guide
  (the guide leads elsewhere, every step) goes back to where they started, again after
  each retry, never pushes the load into the lower shelf, and touches nothing.
* People whose guide leads their way are never judged carried: over the default people
  in "single" on both shelves, the hand stays within :data:`CARRIED_DISTANCE` across the
  moving plan.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.person import CARRIED_DISTANCE, NEAR_GOAL, Person, make_person, population_member
from pvf_gym.conventions import OBS_WRIST


@pytest.fixture(scope="module")
def env() -> Any:
    env = gym.make(pvf_gym.ENV_ID, assistance="single")
    yield env
    env.close()


def _started(env: Any, person: Person, info_task: str, env_task: str, seed: int) -> Any:
    """Reset the env with ``env_task``'s guide; the person is told ``info_task``."""
    obs, info = env.reset(seed=seed, options={"task": env_task})
    person.reset(seed)
    person(obs, {**info, "task": info_task})
    return obs, info


def test_carried_counts_only_the_offset_across_the_moving_plan(env: Any) -> None:
    person = make_person(seed=1, env=env)
    _started(env, person, "upper", "upper", 3)
    assert person._guided[0]
    plan = np.zeros((1, 12))
    plan[0, 0:3] = [0.6, -0.3, 0.4]
    plan[0, 6:9] = [0.0, 0.3, 0.0]  # moving along +y at 0.3 m/s
    person._offset[:] = 0.0
    beside = plan[:, 0:3] + [[0.0, 0.0, -(CARRIED_DISTANCE + 0.01)]]
    behind = plan[:, 0:3] + [[0.0, -(CARRIED_DISTANCE + 0.05), 0.0]]
    slant = plan[:, 0:3] + [[0.0, -0.2, -(CARRIED_DISTANCE - 0.01)]]
    assert person._carried(plan, beside)[0]
    assert not person._carried(plan, behind)[0]  # lagging along the way is no detour
    assert not person._carried(plan, slant)[0]  # 9 cm across, 20 cm behind
    person._offset[:] = [[0.0, 0.0, -0.02]]  # the plan has given 2 cm toward the wrist
    assert not person._carried(plan, beside)[0]
    person._offset[:] = 0.0
    resting = plan.copy()
    resting[0, 6:9] = [0.0, 0.01, 0.0]
    assert not person._carried(resting, beside)[0]  # only while the plan moves
    person._guided[:] = False
    assert not person._carried(plan, beside)[0]  # unguided, nothing carries anyone


def test_a_person_carried_to_the_wrong_shelf_goes_back_to_the_start(env: Any) -> None:
    """The lower guide (single, p = 1) holds a person bound for the upper shelf all episode."""
    person = population_member(0)
    person.bind(env)
    obs, info = _started(env, person, "upper", "lower", 11)
    origin = obs[OBS_WRIST].astype(np.float64)
    ends, backs, deepest = [], 0, -np.inf
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(person(obs, {**info, "task": "upper"}))
        end = person.route[-1]
        if not ends or np.linalg.norm(end - ends[-1]) > 1e-9:
            ends.append(end)
            backs += int(np.linalg.norm(end - origin) < 0.01)
        deepest = max(deepest, float(info["ee_position"][0]))
    assert backs >= 2  # back after the first reach and after a retry
    assert person._corrections[0] <= 3
    assert info["n_collisions"] == 0 and not info["success"]
    assert np.linalg.norm(obs[OBS_WRIST] - origin) < NEAR_GOAL + 0.2
    # never pushed into the lower shelf: the wrist stays well short of its goal's depth
    assert deepest < env.unwrapped.scene.goal_position("lower")[0] - 0.05


def test_people_whose_guide_leads_their_way_are_never_carried(env: Any) -> None:
    worst = 0.0
    for index in range(4):
        person = population_member(index)
        person.bind(env)
        for task in ("upper", "lower"):
            for seed in (5, 6, 7):
                obs, info = env.reset(seed=seed, options={"task": task})
                person.reset(seed)
                terminated = truncated = False
                while not (terminated or truncated):
                    obs, _, terminated, truncated, info = env.step(person(obs, info))
                    assert not person._retreating[0]
                    plan = person._plans.at(person._steps - 1)
                    speed = float(np.linalg.norm(plan[0, 6:9]))
                    if speed > 0.05:
                        along = plan[0, 6:9] / speed
                        off = info["ee_position"] - person.planned_point
                        worst = max(worst, float(np.linalg.norm(off - (off @ along) * along)))
                assert info["success"]
    assert worst < CARRIED_DISTANCE
