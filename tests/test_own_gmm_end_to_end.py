"""GMM files to a benchmark in commands only: import, ends, scene new, benchmark with people."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
from test_gmm_import import ENDS, four_files

import pvf_gym
from pvf_gym.cli import main

ENV = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def test_four_gmms_sharing_a_start_to_a_scene_and_a_benchmark(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = four_files(tmp_path / "gmm")  # priors sum to 1.00001, as in the authors' files
    lib, goals, scene = tmp_path / "lib.npz", tmp_path / "goals.csv", tmp_path / "my_scene.xml"
    assert (
        main(["guides", "import", *map(str, files), "--format", "graiola", "--out", str(lib)]) == 0
    )
    assert main(["guides", "ends", str(lib), "--out", str(goals)]) == 0
    assert (
        main(["scene", "new", "--goals", str(goals), "--out", str(scene), "--guides", str(lib)])
        == 0
    )
    assert main(["guides", "check", str(lib), "--xml-file", str(scene)]) == 0
    assert "4 of 4 guides end at a goal of my_scene.xml" in capsys.readouterr().out
    # Forgetting the scene is one error naming a guide, the nearest goal and xml_file=.
    with pytest.raises(
        ValueError, match=r"guide 'shelf\d'.* cm from goal_(upper|lower).*xml_file="
    ):
        gym.make(pvf_gym.ENV_ID, guides=str(lib))
    out = tmp_path / "run"
    argv = [str(Path(sys.executable).parent / "pvf"), "benchmark", "--operators", "population",
            "--users", "1", "--episodes", "1", "--workers", "1", "--no-progress",
            "--env-kwarg", f"xml_file={scene}", "--env-kwarg", f"guides={lib}", "--out", str(out)]  # fmt: skip
    done = subprocess.run(argv, cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    table = (out / "table.md").read_text()
    assert table.startswith("# pvf benchmark on my_scene.xml (pvf_gym/Cupboard-v0)")
    assert "## my_scene.xml (pvf_gym/Cupboard-v0)" in (out / "leaderboard.md").read_text()
    with open(out / "episodes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * 3  # 4 tasks x 3 modes, one user, one episode
    assert {r["task"] for r in rows} == set(ENDS)
