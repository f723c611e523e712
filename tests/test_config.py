"""The env's configuration: one EnvConfig, the same env by keywords or by config."""

from __future__ import annotations

import copy
import dataclasses
import os
import pickle

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym.envs import CupboardEnv, EnvConfig


def _rollout(env: gym.Env, seed: int, steps: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-0.7, 0.7, 3).astype(np.float32))
        out += [obs, np.array([reward])]
    return out


KWARGS = {"max_force": 30.0, "energy_tank": True, "k": 600.0, "assistance_method": "hard"}


def test_config_and_keywords_make_the_same_env() -> None:
    by_kwargs = gym.make(pvf_gym.ENV_ID, **KWARGS)
    by_config = gym.make(pvf_gym.ENV_ID, config=EnvConfig.from_kwargs(**KWARGS))
    assert by_config.unwrapped.config == by_kwargs.unwrapped.config
    assert by_config.unwrapped.config.tank.energy_tank and by_config.unwrapped.max_force == 30.0
    for a, b in zip(_rollout(by_kwargs, 2, 40), _rollout(by_config, 2, 40), strict=True):
        np.testing.assert_array_equal(a, b)
    # The default differs: the run above is not the default env's.
    default = _rollout(gym.make(pvf_gym.ENV_ID), 2, 40)
    assert not all(np.array_equal(a, b) for a, b in zip(default, _rollout(by_kwargs, 2, 40), strict=True))


def test_keywords_beside_a_config_override_it_and_round_trip() -> None:
    config = EnvConfig.from_kwargs(max_force=30.0, task="lower")
    env = CupboardEnv(config=config, max_force=25)
    assert env.max_force == 25.0 and env.task == "lower"
    assert EnvConfig.from_kwargs(**env.config.kwargs()) == env.config
    assert set(env.config.kwargs()) == set(EnvConfig.keywords())


def test_config_is_read_only() -> None:
    env = gym.make(pvf_gym.ENV_ID)
    with pytest.raises(AttributeError):
        env.unwrapped.config = EnvConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        env.unwrapped.config.limits.max_force = 1.0  # type: ignore[misc]
    with pytest.raises(AttributeError, match="reset_noise_scale is read-only"):
        env.unwrapped.reset_noise_scale = 0.2
    assert env.unwrapped.reset_noise_scale == 0.01


def test_pickle_and_deepcopy_keep_a_config_made_env() -> None:
    env = CupboardEnv(config=EnvConfig.from_kwargs(**KWARGS))
    env.reset(seed=5)
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert clone.config == env.config
    twin = copy.deepcopy(env)
    a, b = env.step(np.full(3, 0.3, np.float32)), twin.step(np.full(3, 0.3, np.float32))
    np.testing.assert_array_equal(a[0], b[0])


def test_bad_configuration_is_one_clear_error() -> None:
    with pytest.raises(TypeError, match=r"unknown keyword arguments \['max_forse'\].*max_force"):
        CupboardEnv(max_forse=3.0)
    with pytest.raises(ValueError, match="frame_skip=0 must be > 0"):
        EnvConfig.from_kwargs(frame_skip=0)
    with pytest.raises(ValueError, match="reset_noise_scale='much' must be a float"):
        EnvConfig.from_kwargs(reset_noise_scale="much")
    with pytest.raises(ValueError, match="tank_initial=3.0 must lie in"):
        EnvConfig.from_kwargs(tank_initial=3.0)
    with pytest.raises(ValueError, match="gain k=0.0 must be > 0"):
        EnvConfig.from_kwargs(k=0.0)
    with pytest.raises(ValueError, match="unknown assistance_params"):
        EnvConfig.from_kwargs(assistance_params={"nope": 1.0})
    with pytest.raises(TypeError, match="config must be an EnvConfig"):
        CupboardEnv(config={"max_force": 3.0})  # type: ignore[arg-type]


def test_the_vector_env_takes_a_config_too() -> None:
    config = EnvConfig.from_kwargs(max_force=30.0, frame_skip=5)
    envs = gym.make_vec(pvf_gym.ENV_ID, num_envs=2, config=config)
    try:
        assert all(e.config == config for e in envs.unwrapped.envs)
        envs.reset(seed=0)
        *_, info = envs.step(np.ones((2, 3), np.float32))
        np.testing.assert_allclose(info["operator_force"], np.full((2, 3), 30.0))
    finally:
        envs.close()
