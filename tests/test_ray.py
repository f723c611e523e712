"""The Ray backend: the same ``episodes.csv`` bytes as the local pool, resume across both.

The runs differ in ``--batch`` too (episodes stepped at once per worker): the bytes must not
depend on it either.

One local Ray instance (2 CPUs, no dashboard) serves the whole module: starting one takes
seconds, so every test here that runs on Ray shares it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from pvf_gym.benchmark.backends import LOOPBACK_ONLY
from pvf_gym.cli import main

os.environ.setdefault(LOOPBACK_ONLY, "0")  # this module's Ray instance stays on 127.0.0.1
ray = pytest.importorskip("ray")

TINY = ["benchmark", "--operators", "population", "--users", "1", "--modes", "none,multi",
        "--no-progress"]  # fmt: skip
RESUMED = ["benchmark", "--operators", "population", "--users", "1", "--episodes", "8",
           "--no-progress"]  # fmt: skip
CLI = "import sys; from pvf_gym.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.fixture(scope="module")
def ray_instance() -> Iterator[Any]:
    """A local Ray instance for the module; the CLI uses it instead of starting its own."""
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    assert ray.nodes()[0]["NodeManagerAddress"] == "127.0.0.1"
    yield ray
    ray.shutdown()


def test_ray_and_local_write_byte_identical_episodes(tmp_path: Path, ray_instance: Any) -> None:
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert main([*TINY, "--episodes", "2", "--workers", "1", "--batch", "1",
                 "--out", str(local)]) == 0  # fmt: skip
    assert main([*TINY, "--episodes", "2", "--workers", "2", "--backend", "ray", "--batch", "3",
                 "--out", str(remote)]) == 0  # fmt: skip
    assert (local / "episodes.csv").read_bytes() == (remote / "episodes.csv").read_bytes()
    assert (local / "table.md").read_text() == (remote / "table.md").read_text()
    assert ray.is_initialized(), "a caller's Ray instance is left running"


def _session_alive(sid: int) -> bool:
    """Whether any process of session ``sid`` (the killed run, its Ray daemons) still runs."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid:
            return True
    return False


def _kill_part_way(args: list[str], out: Path) -> list[str]:
    """Start ``pvf`` in its own session, kill -9 it once 5 rows are in; the rows kept."""
    csv_path = out / "episodes.csv"
    proc = subprocess.Popen([sys.executable, "-c", CLI, *args, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    deadline = time.time() + 180
    while time.time() < deadline and proc.poll() is None:
        if csv_path.exists() and csv_path.read_text().count("\n") >= 6:
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 30
    while _session_alive(proc.pid) and time.time() < deadline:
        time.sleep(0.1)
    assert not _session_alive(proc.pid), "the killed run's Ray processes must go with it"
    data = csv_path.read_bytes()
    kept = data[: data.rfind(b"\n") + 1].decode().splitlines()[1:]
    assert 5 <= len(kept) < 48, "the kill should land part-way"
    return kept


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """``episodes.csv`` of the resumed design run without interruption (local, in-process)."""
    out = tmp_path_factory.mktemp("reference")
    assert main([*RESUMED, "--workers", "1", "--out", str(out)]) == 0
    return (out / "episodes.csv").read_bytes()


def test_a_ray_run_killed_part_way_resumes_on_the_local_backend(
    tmp_path: Path, ray_instance: Any, reference: bytes
) -> None:
    out = tmp_path / "run"
    kept = _kill_part_way([*RESUMED, "--backend", "ray", "--workers", "2", "--batch", "4"], out)
    assert main([*RESUMED, "--workers", "1", "--batch", "1", "--out", str(out)]) == 0
    after = (out / "episodes.csv").read_text().splitlines()[1:]
    assert set(kept) <= set(after), "finished rows must survive unchanged"
    assert (out / "episodes.csv").read_bytes() == reference


def test_a_local_run_cut_part_way_resumes_on_ray(
    tmp_path: Path, ray_instance: Any, reference: bytes
) -> None:
    """What a kill -9 leaves of a local run (tests/test_benchmark.py): rows and a torn line."""
    out = tmp_path / "run"
    out.mkdir()
    lines = reference.splitlines(keepends=True)
    (out / "episodes.csv").write_bytes(b"".join(lines[:6]) + lines[6][:7])
    assert main([*RESUMED, "--backend", "ray", "--workers", "2", "--out", str(out)]) == 0
    assert (out / "episodes.csv").read_bytes() == reference


def test_a_sweep_on_ray_writes_the_local_sweep_bytes(tmp_path: Path, ray_instance: Any) -> None:
    sweep = ["sweep", "--param", "k=300,1500", "--operators", "population", "--users", "1",
             "--episodes", "1", "--modes", "multi", "--no-progress"]  # fmt: skip
    assert main([*sweep, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    assert main([*sweep, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    for name in ("sweep.csv", "points/000_k=300/episodes.csv", "points/001_k=1500/episodes.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "ray" / name).read_bytes()


def test_train_on_ray_writes_one_run_folder_per_seed_as_a_local_run(
    tmp_path: Path, ray_instance: Any
) -> None:
    tiny = ["train", "--algo", "ppo", "--timesteps", "128", "--n-envs", "1", "--vec-env", "dummy",
            "--hparam", "n_steps=64", "--hparam", "batch_size=64", "--hparam", "n_epochs=1",
            "--max-episode-steps", "50", "--eval-freq", "100000", "--final-eval-episodes", "1",
            "--final-eval-modes", "multi", "--no-progress"]  # fmt: skip
    grid = tmp_path / "grid"
    assert main([*tiny, "--backend", "ray", "--seeds", "0,1", "--out", str(grid)]) == 0
    metas = {s: json.loads((grid / f"ppo_seed{s}" / "model.json").read_text()) for s in (0, 1)}
    assert [metas[s]["config"]["seed"] for s in (0, 1)] == [0, 1]
    assert all(m["timesteps"] == 128 for m in metas.values())
    local = tmp_path / "local"
    assert main([*tiny, "--seed", "1", "--out", str(local)]) == 0
    alone = json.loads((local / "model.json").read_text())
    assert alone["evaluation"] == metas[1]["evaluation"], "a Ray task trains the same model"


def test_a_local_ray_instance_started_by_pvf_stays_on_loopback() -> None:
    code = ("from pvf_gym.benchmark.backends import connect_ray; c = connect_ray(None, 1); "
            "print(c.ray.nodes()[0]['NodeManagerAddress']); c.close()")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k != LOOPBACK_ONLY}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True, timeout=120)  # fmt: skip
    assert out.stdout.strip().splitlines()[-1] == "127.0.0.1"
