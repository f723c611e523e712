"""The native batched vector env: bit for bit the same as N single envs in SyncVectorEnv."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pvf_gym
from pvf_gym.envs.vector import CupboardVectorEnv


def _native(n: int, **kwargs: Any) -> gym.vector.VectorEnv:
    return gym.make_vec(pvf_gym.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        **kwargs)  # fmt: skip


def _sync(n: int, mode: AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any) -> Any:
    return gym.vector.SyncVectorEnv(
        [lambda: gym.make(pvf_gym.ENV_ID, **kwargs) for _ in range(n)], autoreset_mode=mode
    )


def _assert_same_info(a: dict[str, Any], b: dict[str, Any], where: str) -> None:
    assert list(a) == list(b), where
    for key, value in b.items():
        if isinstance(value, dict):
            _assert_same_info(a[key], value, f"{where} {key}")
        elif value.dtype == object and key == "final_obs":
            for x, y in zip(a[key], value, strict=True):
                assert (x is None and y is None) or np.array_equal(x, y), f"{where} {key}"
        else:
            assert a[key].dtype == value.dtype, f"{where} {key}: {a[key].dtype} != {value.dtype}"
            assert np.array_equal(a[key], value), f"{where} {key}: {a[key]} != {value}"


def _assert_same_run(native: Any, sync: Any, actions: np.ndarray, seed: int = 7) -> None:
    obs_a, info_a = native.reset(seed=seed)
    obs_b, info_b = sync.reset(seed=seed)
    assert np.array_equal(obs_a, obs_b) and obs_a.dtype == obs_b.dtype
    _assert_same_info(info_a, info_b, "reset")
    for t, action in enumerate(actions):
        out_a, out_b = native.step(action), sync.step(action)
        for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
            assert out_a[k].dtype == out_b[k].dtype, f"step {t} {name}"
            assert np.array_equal(out_a[k], out_b[k]), f"step {t} {name}"
        _assert_same_info(out_a[4], out_b[4], f"step {t}")


def test_steps_truncation_and_next_step_autoreset_equal_single_envs() -> None:
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1.5, 1.5, (30, 3, 3)).astype(np.float32)  # beyond ±1: clipped
    native = _native(3, max_episode_steps=12)
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    _assert_same_run(native, _sync(3, max_episode_steps=12), actions)
    truncated = [native.step(a)[3] for a in actions[:13]]
    assert any(t.all() for t in truncated), "the run reached the time limit"


def test_termination_and_same_step_autoreset_equal_single_envs() -> None:
    loose = {"success_tolerance": 10.0, "success_speed": 10.0, "max_episode_steps": 5}
    actions = np.zeros((6, 2, 3), np.float32)
    native = _native(2, autoreset_mode=AutoresetMode.SAME_STEP, **loose)
    _assert_same_run(native, _sync(2, AutoresetMode.SAME_STEP, **loose), actions)
    native.reset(seed=0)
    _, _, terminated, _, info = native.step(actions[0])
    assert terminated.all() and info["_final_obs"].all(), "every copy succeeded at once"
    assert info["final_info"]["success"].all()
    _assert_same_run(_native(2, **loose), _sync(2, **loose), actions)


def test_a_physics_error_in_one_copy_equals_the_single_env() -> None:
    kwargs = {"max_force": 1e12}
    actions = np.zeros((4, 2, 3), np.float32)
    actions[:, 0] = 1.0  # only copy 0 is pushed into instability
    native = _native(2, **kwargs)
    _assert_same_run(native, _sync(2, **kwargs), actions)
    native.reset(seed=7)
    info = native.step(actions[0])[4]
    assert info["physics_error"].tolist() == [True, False] and info["physics_warning"][0]


def test_bad_actions_and_stepping_before_reset_are_refused() -> None:
    env = CupboardVectorEnv(num_envs=2)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros((2, 3)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 3\), got \(3,\)"):
        env.step(np.zeros(3))
    bad = np.zeros((2, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="action of env 1 must be finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="num_envs=0 must be >= 1"):
        CupboardVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match=r"num_threads=0 must be >= 1"):
        CupboardVectorEnv(num_envs=1, num_threads=0)
