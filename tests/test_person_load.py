"""A person's internal model of the robot they move: the load's inertia, fed forward.

* :meth:`CupboardScene.wrist_inertia` against an independent computation: the wrench it
  gives for an acceleration with the orientation held, put through MuJoCo's own
  factorisation of M (``mj_solveM`` after ``mj_forward``), gives back that acceleration
  and no angular one.
* :func:`internal_model_force`, :func:`tabulated_acceleration` and
  :func:`affordable_duration` against hand arithmetic; a stretched plan's planned force
  peaks at the comfort force; :func:`force_to_give` by hand.
* A person told the episode is guided plans the same route faster: the guide takes the
  force that turns the load, and only the force along the way limits the plan.
* In the env, in "none": people with an internal model stop at the goal where the same
  people with a bare impedance overshoot it.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import pvf_gym
from agents.person import (
    PersonParams,
    affordable_duration,
    affordable_plan,
    force_to_give,
    internal_model_force,
    make_person,
    minimum_jerk_duration,
    peak_feedforward,
)
from agents.planning import PlannedPath, tabulated_acceleration
from pvf_gym.scene.cupboard import CupboardScene


def test_wrist_inertia_gives_back_the_acceleration_with_the_orientation_held() -> None:
    scene = CupboardScene()
    lam = scene.wrist_inertia()
    assert lam.shape == (3, 3)
    np.testing.assert_allclose(lam, lam.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(lam) > 0.5)  # kilograms of arm, not grams
    # The full 6-D operational-space inertia from MuJoCo's factorisation, independently.
    m, d = scene.model, mujoco.MjData(scene.model)
    d.qpos[scene.qpos_ids] = scene.home_qpos
    mujoco.mj_forward(m, d)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, scene.wrist_site_id)
    jac = np.vstack([jacp, jacr])
    minv_jt = np.zeros((6, m.nv))
    mujoco.mj_solveM(m, d, minv_jt, np.ascontiguousarray(jac))
    inverse = jac @ minv_jt.T  # J M⁻¹ Jᵀ, 6 x 6
    accel = np.array([0.3, -0.2, 0.5])
    wrench = np.linalg.solve(inverse, np.concatenate([accel, np.zeros(3)]))
    np.testing.assert_allclose(wrench[:3], lam @ accel, rtol=1e-9)
    # The free-rotation apparent mass is a different (smaller) one: the held orientation counts.
    free = np.linalg.inv(inverse[:3, :3])  # (J_p M⁻¹ J_pᵀ)⁻¹: the rotation left free
    assert not np.allclose(free, lam, rtol=0.05)


def test_internal_model_force_by_hand() -> None:
    lam = np.diag([9.0, 5.0, 4.0])
    lam[0, 1] = lam[1, 0] = 1.0
    acc = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, -1.0]])
    np.testing.assert_allclose(
        internal_model_force(lam, 0.5, acc), [[4.5, 0.5, 0.0], [1.0, 5.0, -2.0]]
    )
    assert np.all(internal_model_force(lam, 0.0, acc) == 0.0)


def test_tabulated_acceleration_by_hand() -> None:
    dt = 0.02
    t = np.arange(6) * dt
    velocity = np.stack([0.5 * t, -t, 3.0 * t * t], axis=1)
    acc = tabulated_acceleration(velocity, dt)
    np.testing.assert_allclose(acc[1:-1, 0], 0.5)
    np.testing.assert_allclose(acc[1:-1, 1], -1.0)
    np.testing.assert_allclose(acc[1:-1, 2], 6.0 * t[1:-1], atol=1e-12)  # central: exact on t²
    assert np.all(acc[-1] == 0.0)  # the plan rests after its last row
    assert np.all(tabulated_acceleration(velocity[:1], dt) == 0.0)


def test_affordable_duration_stretches_a_plan_to_the_comfort_force() -> None:
    assert affordable_duration(1.0, 10.0, 20.0) == 1.0
    assert affordable_duration(1.0, 40.0, 10.0) == pytest.approx(2.0)
    lam = np.diag([9.5, 8.7, 9.6])
    via = np.array([[0.6, -0.4, 0.35], [0.6, -0.1, 0.45], [0.86, 0.0, 0.52]])
    dt = 0.02
    plan = PlannedPath(via, 0.8, 0.0)
    peak = peak_feedforward(plan, lam, 1.0, dt)
    assert peak > 25.0  # a fast reach of a 9 kg wrist wants more than the person gives
    once = PlannedPath(via, affordable_duration(plan.duration, peak, 25.0), 0.0)
    assert once.duration == pytest.approx(0.8 * math.sqrt(peak / 25.0))
    # 1/T² scaling is only near on a sampled polyline; the plan is stretched until it holds.
    person = PersonParams(comfort_force=25.0, internal_model=1.0)
    slower = affordable_plan(via, 0.8, 0.0, person, lam, dt)
    assert slower.duration >= once.duration
    assert peak_feedforward(slower, lam, 1.0, dt) == pytest.approx(25.0, rel=0.011)
    unhurried = affordable_plan(via, 5.0, 0.0, person, lam, dt)
    assert unhurried.duration == 5.0  # an affordable plan is left as it is


def _overshoot_cm(env: Any, internal_model: float, j: int) -> float:
    base = env.unwrapped
    person = make_person(seed=[7001, j], change_of_mind=0.0, internal_model=internal_model)
    person.bind(env)
    obs, info = env.reset(seed=100 + j, options={"task": "upper"})
    person.reset(seed=100 + j)
    goal = base.task_goal("upper")
    deepest = -np.inf
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(person(obs, info))
        deepest = max(deepest, float(base.scene.wrist_position[0] - goal[0]))
        if terminated or truncated:
            break
    return 100.0 * deepest


def test_an_internal_model_stops_people_at_the_goal_a_bare_impedance_overshoots() -> None:
    """Into the upper shelf (+x, where the wrist's apparent mass is about 9.5 kg)."""
    env = gym.make(pvf_gym.ENV_ID, assistance="none")
    try:
        with_model = [_overshoot_cm(env, 0.9, j) for j in range(4)]
        bare = [_overshoot_cm(env, 0.0, j) for j in range(4)]
    finally:
        env.close()
    assert max(with_model) < 1.0, with_model
    assert max(bare) > 2.0, bare


def test_internal_model_force_of_a_row_is_its_own_bits_in_any_batch() -> None:
    """Row k's feedforward is the same bits alone and among 500 rows (a BLAS matrix product's
    are not: they depend on how many rows it is given)."""
    lam = CupboardScene().wrist_inertia()
    acc = np.random.default_rng(0).normal(size=(500, 3))
    batch = internal_model_force(lam, 0.85, acc)
    for k in (0, 3, 17, 499):
        assert np.array_equal(batch[k], internal_model_force(lam, 0.85, acc[k : k + 1])[0])


def test_force_to_give_leaves_the_normal_part_to_a_guide_by_hand() -> None:
    """Guided rows push only the component along the planned motion; unguided rows and rows
    at rest push the whole force."""
    force = np.array([[3.0, 4.0, 5.0], [3.0, 4.0, 5.0], [3.0, 4.0, 5.0], [1.0, -2.0, 2.0]])
    velocity = np.array([[0.0, 2.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    guided = np.array([True, False, True, True])
    given = force_to_give(force, velocity, guided)
    np.testing.assert_allclose(given[0], [0.0, 4.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(given[1], force[1])
    np.testing.assert_array_equal(given[2], force[2])  # no motion, no direction to keep
    # (1, -2, 2)·(1, 1, 0)/√2 = -1/√2 along (1, 1, 0)/√2: (-0.5, -0.5, 0).
    np.testing.assert_allclose(given[3], [-0.5, -0.5, 0.0], atol=1e-15)


def _first_plan(env: Any, person: Any, seed: int, mode: str, drop: bool = False) -> Any:
    obs, info = env.reset(seed=seed, options={"assistance": mode, "task": "upper"})
    person.reset(seed)
    if drop:
        info = {k: v for k, v in info.items() if k != "assistance"}
    person(obs, info)
    return person._plan_list[0], person._vias[0].copy()


def test_a_guided_person_plans_for_the_force_along_the_way_only() -> None:
    """The same person and seed: unassisted, the plan is slowed until the whole feedforward
    is within the comfort force (the turn into the shelf decides it); told the episode is
    guided, the plan is slowed only for the force along it, so it is faster, and its own
    tangential peak is within the comfort force while the whole force is not. A person not
    told the mode (no ``assistance`` in the info) plans as unassisted."""
    env = gym.make(pvf_gym.ENV_ID)
    try:
        person = make_person(seed=[7001, 2], change_of_mind=0.0, comfort_force=22.0, speed=0.35)
        person.bind(env)
        lam, dt, fraction = person.load_inertia, env.unwrapped.dt, person.params.internal_model
        alone, via_alone = _first_plan(env, person, 5, "none")
        guided, via_guided = _first_plan(env, person, 5, "single")
        multi, _ = _first_plan(env, person, 5, "multi")
        untold, _ = _first_plan(env, person, 5, "single", drop=True)
    finally:
        env.close()
    np.testing.assert_array_equal(via_alone, via_guided)  # the same route, only its timing
    length = float(np.sum(np.linalg.norm(np.diff(via_alone, axis=0), axis=1)))
    assert alone.duration > 1.2 * minimum_jerk_duration(length, person.params.speed)
    assert peak_feedforward(alone, lam, fraction, dt) <= 1.01 * 22.0
    assert guided.duration < 0.9 * alone.duration
    assert peak_feedforward(guided, lam, fraction, dt, guided=True) <= 1.01 * 22.0
    assert peak_feedforward(guided, lam, fraction, dt) > 1.1 * 22.0
    assert multi.duration == guided.duration
    assert untold.duration == alone.duration


def test_force_to_give_of_a_row_is_its_own_bits_in_any_batch() -> None:
    """Row k's share is the same bits alone and among 500 rows, guided or not."""
    rng = np.random.default_rng(1)
    force, velocity = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    guided = rng.uniform(size=500) < 0.5
    batch = force_to_give(force, velocity, guided)
    for k in (0, 3, 17, 499):
        alone = force_to_give(force[k : k + 1], velocity[k : k + 1], guided[k : k + 1])[0]
        assert np.array_equal(batch[k], alone)
