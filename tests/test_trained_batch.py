"""Trained operators as batch operators: row k's action is the same bits at any batch size."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import agents
import pvf_gym
from agents import trained
from agents.limits import Limits
from agents.trained import INFERENCE_ROWS, LimitedOperator
from pvf_gym.benchmark.operator import check_operator, has_batch, reset_rows, stack_infos
from pvf_gym.cli import main

SHIPPED_MODES = ("ppo", "sac")
"""The algorithms of the limited models trained here (no shipped operator is a limited one:
they act through a human body, agents.body)."""
STEPS, RESTART = 24, 12
"""Steps per row, and the step at which the even rows start a second episode."""


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A tiny `pvf train --modes ... --body limits` model of each algorithm, by name."""
    folders = {}
    for algo in SHIPPED_MODES:
        out = tmp_path_factory.mktemp(f"limited_{algo}")
        budget = (["--hparam", "n_steps=64", "--hparam", "batch_size=64", "--hparam", "n_epochs=1"]
                  if algo == "ppo" else ["--hparam", "learning_starts=32", "--hparam",
                                         "batch_size=32"])  # fmt: skip
        argv = ["train", "--algo", algo, "--modes", "none,single,multi", "--body", "limits",
                "--timesteps", "128", "--n-envs", "2", "--vec-env", "dummy", *budget,
                "--max-episode-steps", "30", "--eval-freq", "100000", "--final-eval-episodes",
                "1", "--final-eval-modes", "none", "--no-progress", "--out", str(out)]  # fmt: skip
        assert main(argv) == 0
        folders[algo] = out
    return folders


def _seeds(n: int) -> list[int]:
    return [100 + 7 * k for k in range(n)]


def _drive_batch(operator: Any, envs: list[gym.Env[Any, Any]]) -> np.ndarray:
    """All copies through one operator's ``act_batch``; the (STEPS, n, 3) actions.

    At step RESTART the even rows start a new episode (env reset and ``reset_batch`` on a
    mask of those rows), so a partial reset is part of the run.
    """
    n = len(envs)
    seeds = _seeds(n)
    firsts = [env.reset(seed=seed) for env, seed in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in firsts])
    infos = [i for _, i in firsts]
    reset_rows(operator, seeds, np.ones(n, dtype=np.bool_))
    actions = []
    for t in range(STEPS):
        if t == RESTART:
            mask = np.arange(n) % 2 == 0
            again = [s + 1 for s in seeds]
            for k in np.flatnonzero(mask):
                obs[k], infos[k] = envs[k].reset(seed=again[k])
            reset_rows(operator, again, mask)
        action = operator.act_batch(obs, stack_infos(infos))
        assert action.shape == (n, 3) and action.dtype == np.float32
        actions.append(action)
        for k, env in enumerate(envs):
            obs[k], _, _, _, infos[k] = env.step(action[k])
    return np.stack(actions)


def _drive_alone(operator: Any, env: gym.Env[Any, Any], k: int) -> np.ndarray:
    """Row k's copy alone through ``reset(seed)``/``__call__``; the (STEPS, 3) actions."""
    seed = _seeds(k + 1)[k]
    obs, info = env.reset(seed=seed)
    operator.reset(seed=seed)
    actions = []
    for t in range(STEPS):
        if t == RESTART and k % 2 == 0:
            obs, info = env.reset(seed=seed + 1)
            operator.reset(seed=seed + 1)
        action = operator(obs, info)
        actions.append(action)
        obs, _, _, _, info = env.step(action)
    return np.stack(actions)


@pytest.mark.parametrize("n", [1, 3, 40])
@pytest.mark.parametrize("name", SHIPPED_MODES)
def test_batch_rows_equal_single_calls_bit_for_bit(
    name: str, n: int, limited: dict[str, Path]
) -> None:
    """Real env copies, one per row: act_batch row k is what a lone operator does for copy k.

    40 rows cross an inference block (32), and the even rows restart mid-run, so the
    per-row delay FIFO and force of the limits are exercised through a partial reset.
    """
    batched, alone = agents.load(limited[name]), agents.load(limited[name])
    assert isinstance(batched, LimitedOperator) and has_batch(batched)
    assert batched.limits.delay_steps(0.02) < RESTART  # the delay FIFO fills before the restart
    envs = [gym.make(pvf_gym.ENV_ID) for _ in range(n)]
    batched.bind(envs[0])
    alone.bind(envs[0])
    actions = _drive_batch(batched, envs)
    for k, env in enumerate(envs):
        single = _drive_alone(alone, env, k)
        assert np.array_equal(actions[:, k], single), (name, n, k)
        env.close()
    assert np.abs(actions).max() > 0.0  # the operators pushed: not all-zero rows compared


@pytest.mark.parametrize("name", SHIPPED_MODES)
def test_block_path_is_sb3s_policy_and_position_free(name: str, limited: dict[str, Path]) -> None:
    """The blocked inference computes SB3's policy (1e-5) and a row's bits ignore the others."""
    from stable_baselines3 import PPO, SAC

    policy = agents.load(limited[name]).policy
    assert isinstance(policy, trained.TrainedOperator)
    zip_path = Path(limited[name]) / trained.MODEL_FILE
    sb3 = {"ppo": PPO, "sac": SAC}[policy.metadata["algo"]].load(str(zip_path), device="cpu")
    rng = np.random.default_rng(3)
    obs = rng.normal(0.0, 0.3, size=(INFERENCE_ROWS + 9, 15)).astype(np.float32)
    actions = policy.predict_batch(obs)
    for k in range(len(obs)):
        reference, _ = sb3.predict(policy.normalize(obs[k]), deterministic=True)
        np.testing.assert_allclose(actions[k], np.clip(reference, -1, 1), rtol=0, atol=1e-5)
        assert np.array_equal(policy.predict(obs[k]), actions[k])
    order = rng.permutation(len(obs))
    assert np.array_equal(policy.predict_batch(obs[order]), actions[order])
    assert np.array_equal(policy.predict_batch(obs[5:8]), actions[5:8])
    assert policy.predict_batch(obs[:0]).shape == (0, 3)


class _Echo:
    """A policy without ``predict_batch``: its command is the first three entries it sees."""

    name = "echo"
    metadata: dict[str, Any] = {}

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs[:3], dtype=np.float32)


def test_policy_without_predict_batch_and_fixed_row_count() -> None:
    """A one-row policy is called per row, as one-by-one; the row count stays that of the first call."""
    limits = Limits(force_limit_n=30.0, delay_s=0.06, max_force_rate_n_per_s=200.0)
    batched = LimitedOperator(_Echo(), limits, 0.02, 40.0)
    alone = [LimitedOperator(_Echo(), limits, 0.02, 40.0) for _ in range(3)]
    rng = np.random.default_rng(1)
    batched.reset_batch([0, 1, 2], np.ones(3, dtype=np.bool_))
    for t in range(8):
        obs = rng.uniform(-1, 1, (3, 15)).astype(np.float32)
        if t == 4:
            batched.reset_batch([None, None, None], np.array([False, True, False]))
            alone[1].reset()
        expected = np.stack([op(row, {}) for op, row in zip(alone, obs, strict=True)])
        assert np.array_equal(batched.act_batch(obs, {}), expected)
    with pytest.raises(ValueError, match="the number of rows is set by a reset of every row"):
        batched.act_batch(np.zeros((2, 15), np.float32), {})
    with pytest.raises(ValueError, match="one seed per row"):
        batched.reset_batch([0], np.ones(3, dtype=np.bool_))
    with pytest.raises(ValueError, match=r"shape \(15,\)"):
        batched(np.zeros(14, np.float32), {})


@pytest.mark.parametrize("name", SHIPPED_MODES)
def test_check_operator_drives_the_batch(name: str, limited: dict[str, Path]) -> None:
    env = gym.make(pvf_gym.ENV_ID)
    operator = check_operator(name, lambda: agents.load(limited[name]), env)
    assert has_batch(operator) and has_batch(operator.policy)
    env.close()
