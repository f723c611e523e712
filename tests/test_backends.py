"""Backend flags that fail before any work: Ray missing, an address without Ray, bad names."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from pvf_gym.benchmark.backends import BackendError
from pvf_gym.benchmark.batch import env_group
from pvf_gym.benchmark.design import OperatorSpec, make_design
from pvf_gym.benchmark.runner import run_jobs
from pvf_gym.benchmark.worker import CHUNK_BATCHES, THREAD_VARS, batch_order
from pvf_gym.cli import main

TINY = ["benchmark", "--operators", "population", "--users", "1", "--episodes", "1",
        "--modes", "none", "--workers", "1", "--no-progress"]  # fmt: skip


def test_backend_ray_without_ray_is_one_line_saying_how_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(SystemExit) as exc:
        main([*TINY, "--backend", "ray", "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'pip install -e ".[ray]"' in err
    assert not (tmp_path / "run").exists(), "nothing is written before the check"


def test_a_ray_address_without_the_ray_backend_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*TINY, "--ray-address", "auto", "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    assert "--ray-address 'auto' needs --backend ray" in capsys.readouterr().err


def test_an_unknown_backend_names_the_valid_ones() -> None:
    with pytest.raises(BackendError, match="unknown backend 'dask'; valid: local, ray"):
        run_jobs([], [], 1, backend="dask")


def test_chunks_hold_one_operator_and_env_group_each_and_every_episode_once() -> None:
    users = [OperatorSpec(f"u{i}", "agents:StraightPushOperator") for i in range(3)]
    design = make_design(users, ("upper", "lower"), ("none", "single", "multi"), 5, 0,
                         methods=("paper", "escape"))  # fmt: skip
    todo = [(0, s) for s in design]
    for batch, workers in ((4, 2), (16, 2), (1, 1)):
        chunks = batch_order(todo, [{}], batch, workers)
        flat = [item for chunk in chunks for item in chunk]
        assert sorted(s.key for _, s in flat) == sorted(s.key for s in design)
        for chunk in chunks:
            assert len({(s.user, env_group({}, s.mode, s.method)) for _, s in chunk}) == 1
            assert len(chunk) <= CHUNK_BATCHES * batch
            order = [design.index(s) for _, s in chunk]
            assert order == sorted(order), "a chunk keeps design order"
        assert len(chunks) >= 2 * workers
    escape = [s for s in design if s.method == "escape"]
    assert env_group({}, "none", "") == env_group({}, "multi", "paper")
    assert env_group({}, "multi", "escape") != env_group({}, "multi", "paper") and escape


def test_train_on_ray_without_ray_is_one_line_saying_how_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--backend", "ray", "--out", str(tmp_path / "grid")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'pip install -e ".[ray]"' in err


def test_a_worker_pins_torch_even_when_an_operator_imports_it_later() -> None:
    """pin_threads does not import torch (2 s per worker) but still leaves it one thread."""
    import subprocess

    code = ("import sys; from pvf_gym.benchmark.worker import pin_threads; pin_threads(); "
            "assert 'torch' not in sys.modules; import torch; print(torch.get_num_threads())")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)  # fmt: skip
    assert out.stdout.strip() == "1"
