"""A person's limits (agents.limits): each limit binds, modes are drawn, runs reproduce."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.limits import HumanLimits, Limits, LimitState
from agents.trained import LimitedOperator

DT, MAX_FORCE = 0.02, 40.0


def _env(**kwargs: Any) -> HumanLimits:
    return HumanLimits(gym.make(pvf_gym.ENV_ID, max_episode_steps=40), **kwargs)


class _Recorder(gym.Wrapper[Any, Any, Any, Any]):
    """Keeps the env's own (undelayed) observations and the reset options it was given."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.seen: list[np.ndarray] = []
        self.options: list[dict[str, Any] | None] = []

    def reset(self, **kwargs: Any) -> Any:
        obs, info = self.env.reset(**kwargs)
        self.seen.append(obs.copy())
        self.options.append(kwargs.get("options"))
        return obs, info

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        self.seen.append(out[0].copy())
        return out


def test_delay_shifts_observations_by_k_steps() -> None:
    """The wrapper's observation at step t is the raw one of step t - k (k = 8 at 0.15 s)."""
    recorder = _Recorder(gym.make(pvf_gym.ENV_ID, max_episode_steps=40))
    env = HumanLimits(recorder, limits=Limits(delay_s=0.15), modes=["multi"])
    k = env.state.delay
    assert k == 8
    obs, _ = env.reset(seed=1)
    seen = [obs]
    for _ in range(20):
        obs, *_ = env.step(np.array([0.5, 0.0, 0.2], dtype=np.float32))
        seen.append(obs)
    raw = recorder.seen
    for t in range(len(seen)):
        np.testing.assert_array_equal(seen[t], raw[max(t - k, 0)])
    assert not np.array_equal(seen[-1], raw[-1])  # the push moved the wrist meanwhile
    env.close()


def test_rate_limit_bounds_the_force_change() -> None:
    """A step from 0 to full force takes rate * dt per step, never more."""
    state = LimitState(Limits(force_limit_n=35.0, max_force_rate_n_per_s=200.0), DT, MAX_FORCE)
    state.reset(np.zeros(15, dtype=np.float32))
    forces = [np.zeros(3)]
    for _ in range(20):
        forces.append(state.limit(np.array([1.0, 1.0, 0.0])) * MAX_FORCE)
    steps = np.linalg.norm(np.diff(forces, axis=0), axis=1)
    assert steps.max() <= 200.0 * DT + 1e-5
    assert steps[0] == pytest.approx(4.0, abs=1e-5)  # 4 N in 20 ms, not 40
    reversal = state.limit(np.array([-1.0, -1.0, 0.0])) * MAX_FORCE
    assert np.linalg.norm(reversal - forces[-1]) <= 4.0 + 1e-5


def test_force_norm_is_bounded() -> None:
    state = LimitState(Limits(force_limit_n=25.0, max_force_rate_n_per_s=1e6), DT, MAX_FORCE)
    state.reset(np.zeros(15, dtype=np.float32))
    for _ in range(5):
        force = state.limit(np.array([1.0, -1.0, 1.0])) * MAX_FORCE
    assert np.linalg.norm(force) == pytest.approx(25.0, abs=1e-4)
    np.testing.assert_allclose(force / np.linalg.norm(force), np.array([1, -1, 1]) / np.sqrt(3))


def test_the_env_receives_the_limited_force() -> None:
    limits = Limits(force_limit_n=30.0, max_force_rate_n_per_s=200.0, arm_damping_ns_per_m=0.0)
    env = _env(limits=limits, modes=["none"])
    env.reset(seed=0)
    norms = []
    for _ in range(15):
        _, _, _, _, info = env.step(np.ones(3, dtype=np.float32))
        norms.append(float(np.linalg.norm(info["operator_force"])))
    assert norms[0] == pytest.approx(4.0, abs=1e-3)
    assert max(norms) <= 30.0 + 1e-3 and norms[-1] == pytest.approx(30.0, abs=1e-3)
    env.close()


def test_arm_damping_acts_on_the_current_velocity_not_the_delayed_one() -> None:
    """Applied = rate-limited command − b ẋ(now)/max_force, bounded by the force limit."""
    limits = Limits(force_limit_n=30.0, delay_s=0.1, max_force_rate_n_per_s=1e6,
                    arm_damping_ns_per_m=25.0)  # fmt: skip
    state = LimitState(limits, DT, MAX_FORCE)
    still = np.zeros(15, dtype=np.float32)
    state.reset(still)
    moving = still.copy()
    moving[3:6] = [0.2, -0.1, 0.0]  # the wrist now moves at 0.2 m/s in x, -0.1 in y
    seen = state.observe(moving)
    np.testing.assert_array_equal(seen, still)  # the policy still sees the old state...
    command = np.array([0.25, 0.0, 0.0])  # 10 N in x
    applied = state.limit(command) * MAX_FORCE
    # ...but the arm damps the present motion: 10 - 25*0.2 = 5 N in x, +2.5 N in y.
    np.testing.assert_allclose(applied, [5.0, 2.5, 0.0], atol=1e-5)
    np.testing.assert_allclose(state.last * MAX_FORCE, [10.0, 0.0, 0.0])  # the command
    fast = still.copy()
    fast[3] = -2.0  # 50 N of damping would exceed the 30 N limit
    state.observe(fast)
    assert np.linalg.norm(state.limit(command) * MAX_FORCE) == pytest.approx(30.0, abs=1e-4)
    with pytest.raises(ValueError, match="arm_damping_ns_per_m"):
        Limits(arm_damping_ns_per_m=-1.0)


def test_modes_are_drawn_and_set_on_the_controller() -> None:
    env = _env()
    seen: dict[str, set[str]] = {}
    env.reset(seed=3)
    for _ in range(30):
        _, info = env.reset()
        mode = info["assistance"]
        assert env.unwrapped.controller.mode == mode
        seen.setdefault(mode, set()).add(info["task"])
        _, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
        assert info["assistance"] == mode
    assert set(seen) == {"none", "single", "multi"}
    assert all(len(tasks) == 2 for tasks in seen.values())  # the task is drawn too
    env.close()


def test_the_mode_reaches_the_env_as_its_reset_option_only() -> None:
    """The drawn mode is the ``assistance`` reset option; the env's mode is never written."""
    recorder = _Recorder(gym.make(pvf_gym.ENV_ID, assistance="multi", max_episode_steps=40))
    env = HumanLimits(recorder, modes=["none", "single"])
    for seed in range(6):
        _, info = env.reset(seed=seed, options={"task": "upper"})
        options = recorder.options[-1]
        assert options == {"assistance": info["assistance"], "task": "upper"}
        assert env.unwrapped.assistance == info["assistance"] == env.unwrapped.controller.mode
    _, info = env.reset(options={"assistance": "multi"})  # the caller's option wins
    assert info["assistance"] == "multi" == env.unwrapped.controller.mode
    with pytest.raises(AttributeError, match="reset"):
        env.unwrapped.assistance = "none"
    env.close()


def test_same_seed_same_modes_tasks_and_observations() -> None:
    def run() -> tuple[list[str], list[np.ndarray]]:
        env = _env()
        env.reset(seed=7)
        modes, obs = [], []
        for _ in range(8):
            o, info = env.reset()
            o, *_ = env.step(np.array([0.3, 0.1, 0.0], dtype=np.float32))
            modes.append(f"{info['assistance']}/{info['task']}")
            obs.append(o)
        env.close()
        return modes, obs

    (m1, o1), (m2, o2) = run(), run()
    assert m1 == m2
    np.testing.assert_array_equal(np.array(o1), np.array(o2))


def test_bad_limits_and_modes_raise() -> None:
    with pytest.raises(ValueError, match="force_limit_n"):
        Limits(force_limit_n=0.0)
    with pytest.raises(ValueError, match="delay_s"):
        Limits(delay_s=-0.1)
    with pytest.raises(ValueError, match="unknown modes"):
        _env(modes=["guided"])


class _Echo:
    """A stand-in policy whose action is the first three entries of what it sees."""

    name = "echo"
    metadata: dict[str, Any] = {}

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs[:3], dtype=np.float32)


def test_limited_operator_matches_the_training_wrapper() -> None:
    """Acting on raw observations, the operator applies what the wrapper applied in training."""
    limits = Limits(force_limit_n=30.0, delay_s=0.1, max_force_rate_n_per_s=200.0)
    operator = LimitedOperator(_Echo(), limits, DT, MAX_FORCE)
    reference = LimitState(limits, DT, MAX_FORCE)
    rng = np.random.default_rng(0)
    for episode in range(2):
        operator.reset(seed=episode)
        for t in range(12):
            obs = rng.uniform(-1, 1, 15).astype(np.float32)
            seen = reference.reset(obs) if t == 0 else reference.observe(obs)
            expected = reference.limit(seen[:3])
            np.testing.assert_array_equal(operator(obs, {}), expected)


def test_mode_weights_set_the_draw_frequencies() -> None:
    """Weights 3:1:0 draw "none" about three times as often as "single", "multi" never."""
    env = _env(mode_weights=[3.0, 1.0, 0.0])
    env.reset(seed=0)
    drawn = [env.reset()[1]["assistance"] for _ in range(200)]
    assert "multi" not in drawn
    assert 0.65 < drawn.count("none") / len(drawn) < 0.85
    with pytest.raises(ValueError, match="mode_weights"):
        _env(mode_weights=[1.0, 1.0])
    env.close()
