"""``pvf train --vec-env native``: the SB3 adapter of the batched vector env."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.limits import Limits
from agents.training import make_env
from agents.vector import NativeVecEnv
from pvf_gym.cli import main


def test_the_adapter_steps_as_sb3s_dummy_vec_env_of_single_envs() -> None:
    native = NativeVecEnv(2, {}, max_episode_steps=5)
    dummy = DummyVecEnv([lambda: make_env("multi", {}, 5) for _ in range(2)])
    for venv in (native, dummy):
        venv.seed(11)
    assert np.array_equal(native.reset(), dummy.reset())
    actions = np.random.default_rng(2).uniform(-1, 1, (7, 2, 3)).astype(np.float32)
    ended = 0
    for t, action in enumerate(actions):
        native.step_async(action)
        dummy.step_async(action)
        (obs_a, rew_a, done_a, info_a), (obs_b, rew_b, done_b, info_b) = (
            native.step_wait(), dummy.step_wait(),
        )  # fmt: skip
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b), t
        assert rew_a.dtype == rew_b.dtype and np.array_equal(done_a, done_b), t
        for a, b, done in zip(info_a, info_b, done_a, strict=True):
            if done:
                ended += 1
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
                assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"] is True
                assert a["is_success"] == b["is_success"]
                assert a["n_collisions"] == b["n_collisions"]
    assert ended == 2, "both copies hit the 5-step limit once"


def test_a_modes_run_steps_as_dummy_vec_env_of_human_limits_envs() -> None:
    """Per-copy modes and a person's limits: bit for bit SB3's DummyVecEnv of wrapped envs."""
    modes, limits = ["none", "single", "multi"], Limits(delay_s=0.06)
    native = NativeVecEnv(2, {}, max_episode_steps=6, modes=modes, limits=limits)
    dummy = DummyVecEnv([lambda: make_env("multi", {}, 6, modes, limits) for _ in range(2)])
    for venv in (native, dummy):
        venv.seed(5)
    assert np.array_equal(native.reset(), dummy.reset())
    actions = np.random.default_rng(4).uniform(-1, 1, (20, 2, 3)).astype(np.float32)
    seen_modes: set[str] = set()
    for t, action in enumerate(actions):
        native.step_async(action)
        dummy.step_async(action)
        (obs_a, rew_a, done_a, info_a), (obs_b, rew_b, done_b, info_b) = (
            native.step_wait(), dummy.step_wait(),
        )  # fmt: skip
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b), t
        assert np.array_equal(done_a, done_b), t
        for a, b, done in zip(info_a, info_b, done_a, strict=True):
            if done:
                assert a["assistance"] == b["assistance"]
                seen_modes.add(a["assistance"])
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
    assert len(seen_modes) >= 2, "episodes of different modes were compared"
    modes_now = [copy.controller.mode for copy in native.venv.envs]
    assert modes_now == native.modes


def test_pvf_train_native_with_modes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    argv = ["train", "--algo", "ppo", "--timesteps", "128", "--n-envs", "2", "--vec-env",
            "native", "--modes", "none,single,multi", "--body", "limits", "--hparam", "n_steps=64",
            "--hparam", "batch_size=64", "--hparam", "n_epochs=1", "--max-episode-steps",
            "30", "--eval-freq", "100000", "--final-eval-episodes", "1", "--final-eval-modes",
            "multi", "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["config"]["vec_env"] == "native" and meta["config"]["modes"] == [
        "none", "single", "multi"
    ]


def test_pvf_train_runs_on_the_native_vector_env(tmp_path: Path) -> None:
    out = tmp_path / "run"
    argv = ["train", "--algo", "ppo", "--timesteps", "256", "--n-envs", "2", "--vec-env",
            "native", "--hparam", "n_steps=64", "--hparam", "batch_size=64", "--hparam",
            "n_epochs=1", "--max-episode-steps", "50", "--eval-freq", "100000",
            "--final-eval-episodes", "1", "--final-eval-modes", "multi", "--no-progress",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["timesteps"] == 256 and meta["config"]["vec_env"] == "native"
