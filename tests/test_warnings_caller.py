"""The guide-naming warning points at the user's call, and a benchmark shows it once.

It was raised with a fixed ``stacklevel`` and so named Gymnasium's ``registration.py``;
and each worker process showed it again (three times in a run with two workers).
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import pytest

import pvf_gym
from pvf_gym.envs.cupboard import CupboardEnv
from pvf_gym.envs.tasks import GuideNamingWarning


@pytest.fixture
def three(tmp_path: Path) -> Path:
    """A spline library of guides a, b, c: names that match none of the cupboard's tasks."""
    start = [0.62, -0.4, 0.36]
    ends = [[0.85, 0.00, 0.53], [0.55, 0.05, 0.30], [0.45, -0.15, 0.60]]  # a: at goal_upper
    doc = {"format_version": 1, "units": "m", "kind": "spline", "guides": [
        {"name": n, "via_points": [start, e], "tube_std": 0.03} for n, e in zip("abc", ends, strict=True)
    ]}  # fmt: skip
    path = tmp_path / "three.json"
    path.write_text(json.dumps(doc))
    return path


def test_the_warning_names_the_users_gym_make_line(three: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(pvf_gym.ENV_ID, guides=str(three)); line = sys._getframe().f_lineno  # noqa: E702
    naming = [w for w in caught if issubclass(w.category, GuideNamingWarning)]
    assert len(naming) == 1
    assert (naming[0].filename, naming[0].lineno) == (__file__, line)
    assert issubclass(GuideNamingWarning, UserWarning)
    env.close()


def test_the_warning_names_the_users_constructor_line(three: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        CupboardEnv(guides=str(three)); line = sys._getframe().f_lineno  # noqa: E702
    naming = [w for w in caught if issubclass(w.category, GuideNamingWarning)]
    assert [(w.filename, w.lineno) for w in naming] == [(__file__, line)]


def test_a_benchmark_shows_it_once(three: Path, tmp_path: Path) -> None:
    """A fresh interpreter, Python's default filters: the run builds its envs three times
    (the env check, the operator check, the episodes) and shows the warning once."""
    done = subprocess.run(
        [sys.executable, "-c", "import sys; from pvf_gym.cli import main; sys.exit(main(sys.argv[1:]))",
         "benchmark", "--operators", "population", "--users", "1", "--episodes", "1",
         "--tasks", "a", "--modes", "none,multi", "--workers", "1", "--no-progress",
         "--env-kwarg", f"guides={three}", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stderr.count("GuideNamingWarning") == 1, done.stderr
    assert "registration.py" not in done.stderr


def test_a_remote_worker_leaves_the_warning_to_the_driver(three: Path) -> None:
    """A pool or Ray worker (remote=True) builds its envs without showing it again."""
    from pvf_gym.benchmark.worker import EpisodeWorker

    with warnings.catch_warnings(record=True) as caught:  # restores the filters after
        warnings.simplefilter("always")
        EpisodeWorker([], [{"guides": str(three)}])._env(0, "multi")
        assert sum(issubclass(w.category, GuideNamingWarning) for w in caught) == 1
        EpisodeWorker([], [{"guides": str(three)}], remote=True)._env(0, "multi")
        assert sum(issubclass(w.category, GuideNamingWarning) for w in caught) == 1
