"""A user's own task end to end: 18 CSV demos of 3 reaches -> named guides -> env -> benchmark."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest
from test_learn_own_task import three_reaches
from test_tasks import bare_cupboard

import pvf_gym
from pvf_gym.cli import main
from pvf_gym.guides import GuideLibrary


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("own")
    three_reaches(root / "csv")
    out = root / "mylib.npz"
    argv = ["guides", "learn", str(root / "csv"), "--names", "a,b,c", "--out", str(out)]
    assert main([*argv, "--components", "3"]) == 0
    return out


@pytest.fixture(scope="module")
def scene(library: Path) -> Path:
    """The shipped cupboard without its tasks: the reaches' goals are their end points.

    (Boards at these end points, by ``pvf scene new``, would clash: one reach ends under
    another's board, which the scene writer refuses.)
    """
    return bare_cupboard(library.parent)


def test_on_the_shipped_cupboard_the_library_is_refused(library: Path) -> None:
    with pytest.raises(ValueError, match=r"no guide ends within 5 cm .*xml_file= may be missing"):
        gym.make(pvf_gym.ENV_ID, guides=str(library))


def test_learned_named_guides_run_every_mode_and_task(library: Path, scene: Path) -> None:
    lib = GuideLibrary.load(library)
    assert lib.names == ["a", "b", "c"]
    for mode in ("none", "single", "multi"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a scene without tasks: no naming warning
            env = gym.make(pvf_gym.ENV_ID, assistance=mode, guides=str(library),
                           xml_file=str(scene))  # fmt: skip
        assert env.unwrapped.tasks == ("a", "b", "c") and env.unwrapped.scene.tasks == ()
        assert env.unwrapped.compiled  # the learned GMR runs compiled
        for task in ("a", "b", "c"):
            obs, info = env.reset(seed=1, options={"task": task})
            for _ in range(5):
                obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
            assert info["task"] == task and np.isfinite(obs).all() and not info["physics_error"]
            assert info["guide_probabilities"].shape == (3,)


def test_the_benchmark_runs_on_them(library: Path, scene: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    argv = ["benchmark", "--operators", "population", "--episodes", "1", "--users", "1", "--modes", "none,multi",
            "--workers", "1", "--no-progress", "--env-kwarg", f"guides={library}",
            "--env-kwarg", f"xml_file={scene}", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert json.loads((out / "design.json").read_text())["tasks"] == ["a", "b", "c"]
