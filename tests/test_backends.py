"""Backend flags that fail before any work: Ray missing, an address without Ray, bad names."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from pvf_gym.benchmark.backends import THREAD_VARS, BackendError, chunk_size
from pvf_gym.benchmark.runner import run_jobs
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


def test_ray_calls_carry_up_to_8_episodes_and_at_least_8_calls_per_worker() -> None:
    assert chunk_size(10_000, 2) == 8
    assert chunk_size(64, 2) == 4
    assert chunk_size(5, 2) == 1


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

    code = ("import sys; from pvf_gym.benchmark.backends import pin_threads; pin_threads(); "
            "assert 'torch' not in sys.modules; import torch; print(torch.get_num_threads())")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)  # fmt: skip
    assert out.stdout.strip() == "1"
