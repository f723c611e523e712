"""Gymnasium conventions a new user relies on: reset order, copies, model/data, reset options."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import pvf_gym
from pvf_gym.envs import CupboardEnv


def test_step_before_reset_raises_reset_needed_also_unwrapped() -> None:
    with pytest.raises(ResetNeeded):
        CupboardEnv().step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ResetNeeded):
        gym.make(pvf_gym.ENV_ID).step(np.zeros(3, dtype=np.float32))
    fresh = pickle.loads(pickle.dumps(CupboardEnv()))
    with pytest.raises(ResetNeeded):
        fresh.step(np.zeros(3, dtype=np.float32))


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)


@pytest.mark.parametrize("energy_tank", [False, True])
def test_deepcopy_continues_identically_for_50_steps(energy_tank: bool) -> None:
    env = gym.make(pvf_gym.ENV_ID, task=None, energy_tank=energy_tank)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(20):  # a state away from the start: carts moved, weights changed
        env.step(rng.uniform(-1, 1, 3).astype(np.float32))
    twin = copy.deepcopy(env)
    assert twin.unwrapped is not env.unwrapped
    assert twin.unwrapped.data is not env.unwrapped.data
    actions = rng.uniform(-1, 1, (50, 3)).astype(np.float32)
    for action in actions:
        a = env.step(action)
        b = twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        _same(a[4], b[4])
    # The random generator is carried too: the next episode starts from the same draw.
    _same(env.reset()[1], twin.reset()[1])
    # The copy is independent: stepping only the original leaves the copy where it was.
    before = twin.unwrapped.data.qpos.copy()
    env.step(np.ones(3, dtype=np.float32))
    np.testing.assert_array_equal(twin.unwrapped.data.qpos, before)


def test_deepcopy_before_reset_still_needs_reset() -> None:
    with pytest.raises(ResetNeeded):
        copy.deepcopy(CupboardEnv()).step(np.zeros(3, dtype=np.float32))


def test_model_and_data_are_the_scenes() -> None:
    env = gym.make(pvf_gym.ENV_ID)
    env.reset(seed=0)
    u = env.unwrapped
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)
    assert u.model is u.scene.model and u.data is u.scene.data
    wrist = mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_SITE, "wrist")
    _, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
    np.testing.assert_array_equal(u.data.site_xpos[wrist], info["ee_position"])
