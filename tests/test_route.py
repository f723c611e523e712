"""The route teacher (agents.route): pure pursuit checked by hand, and it places the object."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.limits import Limits
from agents.route import RouteTeacher
from agents.trained import LimitedOperator
from pvf_gym.benchmark import run_episode

ROUTES = [
    np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
    np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
]


def _obs(x: list[float], v: list[float], goal: list[float]) -> np.ndarray:
    obs = np.zeros(15, dtype=np.float32)
    obs[0:3], obs[3:6], obs[6:9] = x, v, goal
    obs[9:12] = np.subtract(goal, x)
    return obs


def test_follows_the_route_of_the_observed_goal() -> None:
    """At the start of route B: carrot 5 cm along B, v_des 0.2 m/s along B.

    F = 300 * 0.05 + 10 * 0.2 = 17 N in y, i.e. 17/40 of max_force; nothing in x.
    """
    teacher = RouteTeacher(ROUTES, delay_s=0.0)
    action = teacher(_obs([0, 0, 0], [0, 0, 0], [0, 1.0, 0]), {})
    np.testing.assert_allclose(action, [0.0, 17.0 / 40.0, 0.0], atol=1e-6)
    action = teacher(_obs([0, 0, 0], [0, 0, 0], [1.0, 0.01, 0]), {})  # near A's end
    np.testing.assert_allclose(action, [17.0 / 40.0, 0.0, 0.0], atol=1e-6)


def test_plan_command_puts_the_planned_point_on_the_carrot() -> None:
    """In a body (reach 0.1 m): the carrot 5 cm along B is the command 0.5 in y; with a
    delay the carrot is ahead of the predicted wrist; at the end the goal itself."""
    teacher = RouteTeacher(ROUTES, delay_s=0.0)
    np.testing.assert_allclose(teacher.plan_command(_obs([0, 0, 0], [0, 0, 0], [0, 1, 0]), 0.1),
                               [0.0, 0.5, 0.0], atol=1e-6)  # fmt: skip
    late = RouteTeacher(ROUTES, delay_s=0.1)
    command = late.plan_command(_obs([0, 0.2, 0], [0, 0.5, 0], [0, 1, 0]), 0.1)
    np.testing.assert_allclose(command, [0.0, 1.0, 0.0], atol=1e-6)  # (0.25 + 0.05 - 0.2)/0.1
    end = teacher.plan_command(_obs([0, 0.98, 0], [0, 0, 0], [0, 1.0, 0.01]), 0.1)
    np.testing.assert_allclose(end, [0.0, 0.2, 0.1], atol=1e-6)  # (goal - x) / reach


def test_pulls_to_the_goal_at_the_end_and_predicts_through_the_delay() -> None:
    teacher = RouteTeacher(ROUTES, delay_s=0.1)
    # 2 cm before the goal, moving at 0.1 m/s toward it: predicted 1 cm before it.
    # F = 300 * 0.01 + 10 * (0 - 0.1) = 2 N.
    action = teacher(_obs([0, 0.98, 0], [0, 0.1, 0], [0, 1.0, 0]), {})
    np.testing.assert_allclose(action * 40.0, [0.0, 2.0, 0.0], atol=1e-5)


def test_force_saturates_at_the_limit() -> None:
    teacher = RouteTeacher(ROUTES, delay_s=0.0, force_limit=12.0)
    far = teacher(_obs([0.5, 0.5, 0.0], [0, 0, 0], [0, 1.0, 0]), {})
    assert np.linalg.norm(far * 40.0) == pytest.approx(12.0, abs=1e-5)


def test_bad_routes_raise() -> None:
    with pytest.raises(ValueError, match="route 1"):
        RouteTeacher([ROUTES[0], np.zeros((1, 3))])
    with pytest.raises(ValueError, match="at least one route"):
        RouteTeacher([])


@pytest.mark.parametrize("task", ["upper", "lower"])
def test_places_the_object_unguided_under_a_persons_limits(task: str) -> None:
    """In "none" mode, seeing 150 ms old observations, rate- and norm-limited: it places."""
    env = gym.make(pvf_gym.ENV_ID, assistance="none")
    base = env.unwrapped
    operator = LimitedOperator(
        RouteTeacher.from_env(env),
        Limits(),
        base.dt,
        base.max_force,
    )
    log = run_episode(env, operator, seed=10_000, task=task)
    env.close()
    assert log.success and log.n_collisions == 0
    assert log.duration < 5.0
