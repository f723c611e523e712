"""Scripted operators: planning maths, determinism and behaviour in the env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents import HumanParams, make_mind_changer, make_naive, make_population
from agents.planning import PlannedPath, minimum_jerk
from pvf_gym.benchmark import run_episode
from pvf_gym.scene import CupboardScene


def test_minimum_jerk_profile() -> None:
    assert minimum_jerk(0.0) == (0.0, 0.0)
    assert minimum_jerk(1.0) == (1.0, 0.0)
    s, ds = minimum_jerk(0.5)
    assert s == pytest.approx(0.5) and ds == pytest.approx(1.875)  # 30 * 0.25 * 0.25
    h = 1e-6
    for tau in (0.1, 0.3, 0.7):
        fd = (minimum_jerk(tau + h)[0] - minimum_jerk(tau - h)[0]) / (2 * h)
        assert minimum_jerk(tau)[1] == pytest.approx(fd, rel=1e-6)


def test_planned_path_ends_and_velocity() -> None:
    via = np.array([[0.0, 0.0, 0.0], [0.2, 0.1, 0.0], [0.4, 0.0, 0.1]])
    path = PlannedPath(via, duration=2.0, start_time=0.5)
    np.testing.assert_allclose(path.at(0.0)[0], via[0], atol=1e-12)
    np.testing.assert_allclose(path.at(3.0)[0], via[-1], atol=1e-12)
    assert np.all(path.at(0.2)[1] == 0.0) and np.all(path.at(2.6)[1] == 0.0)
    t, h = 1.3, 1e-4
    fd = (path.at(t + h)[0] - path.at(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(path.at(t)[1], fd, rtol=2e-2, atol=1e-3)
    # Mean speed equals length / duration.
    ts = np.linspace(0.5, 2.5, 2001)
    speeds = [np.linalg.norm(path.at(x)[1]) for x in ts]
    assert np.trapezoid(speeds, ts) == pytest.approx(path.length, rel=1e-2)


def test_population_is_distinct_and_reproducible() -> None:
    a, b = make_population(4, seed=0), make_population(4, seed=0)
    assert [u.params for u in a] == [u.params for u in b]
    assert len({u.params for u in a}) == 4
    assert make_population(4, seed=1)[0].params != a[0].params
    with pytest.raises(ValueError, match="n=0"):
        make_population(0)
    with pytest.raises(ValueError, match="speed"):
        HumanParams(speed=0.0)


def _actions(op, seed: int) -> np.ndarray:  # noqa: ANN001
    env = gym.make(pvf_gym.ENV_ID, assistance="multi", task="upper")
    obs, info = env.reset(seed=seed)
    op.reset(seed=seed)
    out = []
    for _ in range(30):
        a = op(obs, info)
        out.append(a)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    return np.array(out)


def test_operators_are_deterministic_for_a_seed() -> None:
    user = make_population(1, seed=3)[0]
    np.testing.assert_array_equal(_actions(user, 7), _actions(user, 7))
    assert not np.array_equal(_actions(user, 7), _actions(user, 8))


@pytest.mark.parametrize(("task", "mode"), [("upper", "single"), ("lower", "single"),
                                           ("lower", "multi")])  # fmt: skip
def test_each_member_of_a_population_of_four_succeeds_with_guides(task: str, mode: str) -> None:
    """The scripted styles are carried by their task's guide.

    Not in "multi" on the upper shelf: with the people's guides the lower tube is the wider
    (its demos spread more), and these scripted styles neither co-contract nor resist, so
    the lower guide holds some of them there (the people results page).
    """
    env = gym.make(pvf_gym.ENV_ID, assistance=mode, task=task)
    for user in make_population(4, seed=0):
        wins = sum(run_episode(env, user, seed=s).success for s in range(10))
        assert wins >= 9, f"{user.name} succeeded {wins}/10 on '{task}' in {mode}"


def test_naive_operator_collides_more_without_guides() -> None:
    counts = {}
    for mode in ("none", "multi"):
        env = gym.make(pvf_gym.ENV_ID, assistance=mode)
        counts[mode] = sum(
            run_episode(env, make_naive(), seed=s, task=t).n_collisions
            for s in range(3)
            for t in ("upper", "lower")
        )
    assert counts["none"] > counts["multi"], counts


@pytest.mark.parametrize(("first", "second"), [("lower", "upper"), ("upper", "lower")])
def test_mind_changer_ends_at_its_second_goal_in_multi(first: str, second: str) -> None:
    scene = CupboardScene()
    env = gym.make(pvf_gym.ENV_ID, assistance="multi", task=second)
    log = run_episode(env, make_mind_changer(scene.goal_position(first)), seed=0)
    # Knowing both goals, the default mind-changer picks the other shelf first by itself.
    auto = run_episode(env, make_mind_changer(), seed=0)
    np.testing.assert_array_equal(auto.positions, log.positions)
    assert log.success
    names = log.guide_names
    p_second = log.probabilities[:, names.index(second)]
    # It first leaned toward the other guide, then the right one won.
    assert p_second.min() < 0.5 and p_second[-1] > 0.99
    np.testing.assert_allclose(log.positions[-1], scene.goal_position(second), atol=0.03)
