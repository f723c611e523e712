"""The batched benchmark: episodes stepped n at a time through the native vector env.

Every row must be the row of the single-env path (``run_episode`` on ``gym.make``), for
the people, a trained operator, a user's operator with state and no ``act_batch``, and one
with ``act_batch`` alone; and ``episodes.csv`` must be the same bytes at any batch size and
worker count, also when a run is stopped and resumed with another batch size.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym.benchmark.batch import EpisodeRecorder
from pvf_gym.benchmark.design import OperatorSpec, make_design, make_kwargs
from pvf_gym.benchmark.episode import run_episode
from pvf_gym.benchmark.measures import episode_measures
from pvf_gym.benchmark.operator import OperatorError, bind_operator, check_operator
from pvf_gym.benchmark.runner import EpisodeError, run_design
from pvf_gym.benchmark.worker import EpisodeFailure, EpisodeWorker
from pvf_gym.cli import main
from pvf_gym.conventions import OBS_GOAL, OBS_WRIST

OPS_MODULE = '''
import numpy as np

class Counter:
    """State per episode (a step count, a seeded gain) and no act_batch: one object per copy."""

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)
        self.gain = self.rng.uniform(2.0, 6.0)
        self.t = 0

    def __call__(self, obs, info):
        self.t += 1
        push = (obs[6:9] - obs[0:3]) * self.gain * min(1.0, self.t / 10)
        return np.clip(push + self.rng.normal(0, 0.05, 3), -1, 1).astype(np.float32)

class Pusher:
    """act_batch alone (no reset_batch, no state): the same push for every row."""

    def reset(self, seed=None):
        pass

    def __call__(self, obs, info):
        return self.act_batch(obs[None], {})[0]

    def act_batch(self, obs, infos):
        return np.clip((obs[:, 6:9] - obs[:, 0:3]) * 4.0, -1, 1).astype(np.float32)

class Broken:
    """act_batch that fails at its fifth call."""

    def reset(self, seed=None):
        self.calls = 0

    def __call__(self, obs, info):
        return np.zeros(3, np.float32)

    def reset_batch(self, seeds, mask):
        self.calls = 0

    def act_batch(self, obs, infos):
        self.calls += 1
        if self.calls == 5:
            raise RuntimeError("boom at five")
        return np.zeros((len(obs), 3), np.float32)

class OneAction(Broken):
    """act_batch that gives one action for the whole batch."""

    def act_batch(self, obs, infos):
        return np.zeros(3, np.float32)

def counter():
    return Counter()

def pusher():
    return Pusher()

def broken():
    return Broken()

def one_action():
    return OneAction()
'''


def test_operator_layout_matches_the_conventions() -> None:
    """The user operators above read the wrist and goal at obs[0:3] and obs[6:9]."""
    assert (OBS_WRIST.start, OBS_WRIST.stop, OBS_GOAL.start, OBS_GOAL.stop) == (0, 3, 6, 9)


@pytest.fixture
def user_ops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A user's operator module beside the run (imported with the current folder on the path)."""
    (tmp_path / "batch_ops_here.py").write_text(OPS_MODULE)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "batch_ops_here", raising=False)
    return "batch_ops_here"


def _specs(module: str) -> list[OperatorSpec]:
    return [
        OperatorSpec("user0", "agents.person:population_member", {"index": 0, "n": 2, "seed": 0}),
        OperatorSpec("ppo", "agents.trained:load", {"name": "ppo"}),
        OperatorSpec("counter", f"{module}:counter"),
        OperatorSpec("pusher", f"{module}:pusher"),
    ]


def _reference_row(spec: Any, operators: dict[str, OperatorSpec]) -> dict[str, Any]:
    """The row of one episode through the single env, as a user would run it."""
    env = gym.make(pvf_gym.ENV_ID, **make_kwargs({}, spec.mode, spec.method))
    op = operators[spec.user].build()
    bind_operator(op, env)
    log = run_episode(env, op, seed=spec.seed, task=spec.task)
    env.close()
    return {"user": spec.user, "task": spec.task, "mode": spec.mode, "episode": spec.episode,
            "seed": spec.seed, **episode_measures(log, spec.mode), "method": spec.method}  # fmt: skip


def test_batched_rows_equal_the_single_env_rows(user_ops: str) -> None:
    specs = _specs(user_ops)
    design = make_design(specs, ("upper", "lower"), ("none", "single", "multi"), 1, 3,
                         methods=("paper", "escape"))  # fmt: skip
    by_name = {s.name: s for s in specs}
    worker = EpisodeWorker(specs, [{}], batch=4)
    results = worker.run_many([(0, s) for s in design])
    failures = [r for r in results if isinstance(r, EpisodeFailure)]
    assert not failures, failures[0].describe() if failures else ""
    rows = {key: row for _, key, row in results}  # type: ignore[misc]
    assert sorted(rows) == sorted(s.key for s in design)
    assert {n for (n, *_), _ in ((k, 0) for k in rows)} == set(by_name)
    for spec in design:
        assert rows[spec.key] == _reference_row(spec, by_name), spec.key


def test_episodes_csv_same_bytes_at_any_batch_workers_and_after_a_resume(
    tmp_path: Path, user_ops: str
) -> None:
    specs = [_specs(user_ops)[i] for i in (0, 2)]
    design = make_design(specs, ("upper", "lower"), ("none", "multi"), 3, 0)
    one = tmp_path / "batch1"
    assert run_design(one, design, specs, workers=1, batch=1)
    reference = (one / "episodes.csv").read_bytes()
    assert reference.count(b"\n") == len(design) + 1
    many = tmp_path / "batch5_2workers"
    assert run_design(many, design, specs, workers=2, batch=5)
    assert (many / "episodes.csv").read_bytes() == reference

    cut = tmp_path / "cut"
    seen = []

    def stop_after_six() -> None:
        seen.append(1)
        if len(seen) == 6:
            raise KeyboardInterrupt

    assert not run_design(cut, design, specs, workers=1, batch=3, on_episode=stop_after_six)
    kept = (cut / "episodes.csv").read_text().splitlines()[1:]
    assert 6 <= len(kept) < len(design), "the run stops part-way, its finished rows kept"
    assert run_design(cut, design, specs, workers=1, batch=2)
    assert (cut / "episodes.csv").read_bytes() == reference


def test_an_operator_error_in_act_batch_names_the_episode_and_step(
    tmp_path: Path, user_ops: str
) -> None:
    specs = [OperatorSpec("broken", f"{user_ops}:broken")]
    design = make_design(specs, ("upper",), ("none",), 3, 0)
    with pytest.raises(EpisodeError) as caught:
        run_design(tmp_path / "run", design, specs, workers=1, batch=3)
    failure = caught.value.failure
    assert (failure.source, failure.step, failure.error_type) == ("operator", 5, "RuntimeError")
    assert "operator 'broken' raised RuntimeError: boom at five at step 5" in str(caught.value)


def test_check_operator_drives_act_batch_and_refuses_one_action_for_all(user_ops: str) -> None:
    env = gym.make(pvf_gym.ENV_ID)
    spec = OperatorSpec("one", f"{user_ops}:one_action")
    with pytest.raises(OperatorError, match=r"act_batch on 2 copies: its actions must be a "
                       r"finite array of shape \(2, 3\)"):  # fmt: skip
        check_operator("one", spec.build, env)
    assert check_operator("pusher", OperatorSpec("p", f"{user_ops}:pusher").build, env)


def _infos(value: float) -> dict[str, Any]:
    """A vector info of two copies whose logged values are all ``value`` (copy 1: −value)."""
    row = np.array([value, -value])
    return {"ee_position": np.repeat(row[:, None], 3, 1), "tracking_error": row.copy(),
            "operator_force": np.zeros((2, 3)), "assistance_force": np.zeros((2, 3)),
            "guide_probabilities": np.zeros((2, 2)), "guide_weights": np.zeros((2, 2)),
            "lyapunov": row.copy(), "object_position": np.zeros((2, 3)),
            "n_collisions": np.zeros(2, int), "success": np.zeros(2, bool),
            "physics_error": np.zeros(2, bool)}  # fmt: skip


def test_recorder_rings_keep_each_episode_across_wraps_and_refills() -> None:
    """Rows of episodes that wrap the ring and start at other steps come back whole."""
    env = gym.make(pvf_gym.ENV_ID).unwrapped
    rec = EpisodeRecorder(2, 4)
    both = np.arange(2)
    rec.start(both, _infos(0.0), ["upper", "lower"])
    for t in (1, 2):
        rec.add(_infos(float(t)), np.array([0.5, 1.0]), ["upper", "upper"])
    first = rec.log(0, _infos(2.0), env, "upper")  # copy 0 ends after 2 steps; copy 1 goes on
    assert first.tracking_errors.tolist() == [0.0, 1.0, 2.0] and first.returns == 1.0
    rec.start(np.array([0]), _infos(10.0), ["lower", "upper"])
    for t in (3, 4, 5):
        rec.add(_infos(float(t)), np.array([0.25, 1.0]), ["lower", "lower"])
    second = rec.log(0, _infos(5.0), env, "lower")
    assert second.tracking_errors.tolist() == [10.0, 3.0, 4.0, 5.0], "wrapped the ring"
    assert second.intents == ["lower"] * 4 and second.returns == 0.75
    with pytest.raises(RuntimeError, match="an episode ran 5 steps, more than the 3"):
        rec.log(1, _infos(5.0), env, "lower")  # copy 1 ran 5 steps: more than the ring holds


def test_bad_batch_is_one_line_with_status_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["benchmark", "--batch", "0", "--no-progress"])
    assert caught.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--batch must be >= 1, got 0" in err


def test_cli_batch_sizes_write_the_same_episodes_and_users(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["benchmark", "--operators", "population", "--users", "2", "--episodes", "1",
            "--modes", "none,multi", "--workers", "1", "--no-progress"]  # fmt: skip
    assert main([*base, "--batch", "1", "--out", str(tmp_path / "b1")]) == 0
    assert main([*base, "--out", str(tmp_path / "default")]) == 0
    out = capsys.readouterr().out
    assert "(local, batch 16 (default))" in out
    for name in ("episodes.csv", "users.csv"):
        assert (tmp_path / "b1" / name).read_bytes() == (tmp_path / "default" / name).read_bytes()


def test_an_env_id_without_a_vector_entry_point_runs_one_episode_at_a_time(
    tmp_path: Path, user_ops: str
) -> None:
    """A user's registration of the env without ``vector_entry_point``: the single-env path."""
    from gymnasium.envs.registration import register, registry

    from pvf_gym.benchmark.runner import Job, run_jobs

    plain = "TestBatch/PlainCupboard-v0"
    if plain not in registry:
        register(id=plain, entry_point="pvf_gym.envs.cupboard:CupboardEnv",
                 max_episode_steps=pvf_gym.MAX_EPISODE_STEPS)  # fmt: skip
    specs = [_specs(user_ops)[2]]
    design = make_design(specs, ("upper",), ("none", "multi"), 2, 0)
    worker = EpisodeWorker(specs, [{}], env_ids=[plain], batch=4)
    assert not worker.vectorised(0)
    done, _ = run_jobs([Job(tmp_path / "plain", design, {}, plain)], specs, 1, batch=4)
    assert done
    assert run_design(tmp_path / "vector", design, specs, workers=1, batch=4)
    plain_rows = (tmp_path / "plain" / "episodes.csv").read_bytes()
    assert plain_rows == (tmp_path / "vector" / "episodes.csv").read_bytes()
