"""Trained operators: `pvf train` end to end (save, resume, load), shipped models, bad files."""

from __future__ import annotations

import json
import re
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import agents
import pvf_gym
from agents import trained
from agents.body import BodyOperator
from agents.person import PersonParams
from agents.trained import META_FILE, MODEL_FILE, NORM_FILE
from agents.training_config import registered_scenes
from pvf_gym.benchmark import run_episode
from pvf_gym.benchmark.operator import bind_operator
from pvf_gym.cli import main

SHIPPED_BODIES = ("ppo", "sac", "ppo_naive", "sac_naive")
"""The shipped operators trained in a human body (agents.body): practised and naive."""
ALL_MODES = ("none", "single", "multi")


def test_ppo_run_saves_resumes_and_loads(tmp_path: Path) -> None:
    """A 2,048-step PPO run through the CLI: stopped at 1,024, resumed to 2,048, loaded."""
    out = tmp_path / "run"
    common = ["--seed", "3", "--n-envs", "2", "--vec-env", "dummy", "--hparam", "n_steps=256"]
    small = ["--hparam", "batch_size=128", "--hparam", "n_epochs=2", "--max-episode-steps", "100"]
    evals = ["--checkpoint-freq", "512", "--eval-freq", "512", "--eval-episodes", "1"]
    final = ["--final-eval-episodes", "1", "--final-eval-modes", "multi", "--no-progress"]
    argv = ["train", "--algo", "ppo", "--timesteps", "1024", "--out", str(out)]
    assert main(argv + common + small + evals + final) == 0
    first = json.loads((out / META_FILE).read_text())
    assert first["timesteps"] == 1024
    assert (out / "checkpoints" / "ckpt_1024_steps.zip").is_file()
    assert (out / "checkpoints" / "ckpt_vecnormalize_1024_steps.pkl").is_file()
    assert any((out / "tb").rglob("events.out.tfevents.*"))

    assert main(["train", "--resume", str(out), "--timesteps", "2048"]) == 0
    meta = json.loads((out / META_FILE).read_text())
    assert meta["timesteps"] == 2048
    assert [s["from_timesteps"] for s in meta["segments"]] == [0, 1024]
    for segment in meta["segments"]:  # what a curve depends on, recorded with it
        assert re.fullmatch(r"[0-9a-f]{40}(\+changes)?", segment["commit"]), segment["commit"]
        assert segment["torch_threads"] >= 1 and segment["cpu_count"] >= 1
    assert (out / "checkpoints" / "ckpt_2048_steps.zip").is_file()
    assert meta["command"].startswith("pvf train --algo ppo --assistance multi --timesteps 2048")
    assert meta["seed"] == 3 and meta["normalize"]["norm_obs"]
    for lib in ("pvf_gym", "stable_baselines3", "torch", "gymnasium", "mujoco"):
        assert meta["versions"][lib]
    result = meta["evaluation"]["multi"]["upper"]
    assert set(result) >= {"success_rate", "mean_time_s", "mean_collisions"}

    norm = out / "checkpoints" / "ckpt_vecnormalize_2048_steps.pkl"
    norm.unlink()
    with pytest.raises(FileNotFoundError, match=re.escape(str(norm))):
        main(["train", "--resume", str(out), "--timesteps", "4096"])

    operator = agents.load(out)
    env = gym.make(pvf_gym.ENV_ID, assistance="multi", max_episode_steps=20)
    log = run_episode(env, operator, seed=0, task="lower")
    assert log.n_steps == 20 or log.success
    env.close()


def test_modes_run_records_limits_curve_and_acts_limited(tmp_path: Path) -> None:
    """A tiny `pvf train --modes` run: limits, per-mode curve and evaluation in model.json."""
    out = tmp_path / "modes"
    argv = ["train", "--algo", "ppo", "--modes", "none,single,multi", "--body", "limits",
            "--force-limit", "25"]
    argv += ["--delay", "0.1", "--force-rate", "150", "--timesteps", "512", "--out", str(out)]
    argv += ["--n-envs", "2", "--vec-env", "dummy", "--hparam", "n_steps=128"]
    argv += ["--hparam", "batch_size=128", "--hparam", "n_epochs=1", "--max-episode-steps", "60"]
    argv += ["--checkpoint-freq", "512", "--eval-freq", "256", "--curve-episodes", "1"]
    argv += ["--final-eval-episodes", "1", "--no-progress"]
    assert main(argv) == 0
    meta = json.loads((out / META_FILE).read_text())
    assert (
        "--modes none,single,multi --force-limit 25 --delay 0.1 --force-rate 150"
        in (meta["command"])
    )
    assert meta["modes"] == list(ALL_MODES)
    limits = meta["limits"]
    assert (limits["force_limit_n"], limits["delay_s"], limits["delay_steps"]) == (25, 0.1, 5)
    assert [p["timesteps"] for p in meta["learning_curve"]] == [256, 512]
    assert set(meta["learning_curve"][0]["success"]) == set(ALL_MODES)
    assert set(meta["evaluation"]) >= set(ALL_MODES)
    assert meta["train_wall_time_s"] > 0

    operator = agents.load(out)
    assert isinstance(operator, trained.LimitedOperator)
    env = gym.make(pvf_gym.ENV_ID, assistance="none", max_episode_steps=30)
    log = run_episode(env, operator, seed=0, task="upper")
    steps = np.linalg.norm(np.diff(log.operator_forces, axis=0), axis=1)
    assert steps.max() <= 150.0 * 0.02 + 1e-4  # the shipped operator limits its own rate
    assert np.linalg.norm(log.operator_forces, axis=1).max() <= 25.0 + 1e-4
    env.close()


@pytest.mark.parametrize("name", SHIPPED_BODIES)
def test_shipped_operators_were_trained_in_a_body_on_every_scene(name: str) -> None:
    """`agents.load(name)`: a policy trained in a human body (no guide), on every scene, in
    at most 45 minutes, with its curve; practised in every mode, or naive ("none" only)."""
    meta = json.loads((trained.operators_root() / name / META_FILE).read_text())
    algo, naive = name.split("_")[0], name.endswith("_naive")
    modes = "none" if naive else "none,single,multi"
    assert meta["command"].startswith(f"pvf train --algo {algo} --modes {modes} ")
    assert "--body human" in meta["command"] and meta["limits"] is None
    assert meta["scenes"] == meta["body"]["env_ids"] == registered_scenes()
    assert meta["train_wall_time_s"] <= 45 * 60 and meta["timesteps"] > 0
    assert meta["learning_curve"] and set(meta["learning_curve"][-1]["success"]) >= set(
        modes.split(",")
    )
    assert (trained.operators_root() / name / MODEL_FILE).stat().st_size < 2**20
    operator = agents.load(name)
    assert isinstance(operator, BodyOperator)
    assert operator.params == PersonParams(**meta["body"]["person"])


@pytest.mark.parametrize("name", SHIPPED_BODIES)
def test_shipped_operator_replays_its_episode(name: str) -> None:
    """One seeded episode twice: the body's noise comes from the seed, so it repeats."""
    operator = agents.load(name)
    env = gym.make(pvf_gym.ENV_ID, assistance="multi", max_episode_steps=120)
    bind_operator(operator, env)
    first = run_episode(env, operator, seed=10_000, task="upper")
    second = run_episode(env, operator, seed=10_000, task="upper")
    np.testing.assert_array_equal(first.positions, second.positions)
    assert np.abs(first.operator_forces).max() > 1.0  # it pushed
    env.close()


@pytest.fixture
def model_copy(tmp_path: Path) -> Path:
    """A writable copy of the shipped PPO model folder (it has normalisation stats)."""
    folder = tmp_path / "ppo_copy"
    shutil.copytree(trained.operators_root() / "ppo", folder)
    return folder


def test_copy_loads_by_folder_and_by_zip(model_copy: Path) -> None:
    assert agents.load(model_copy).metadata["algo"] == "ppo"
    assert agents.load(model_copy / MODEL_FILE).metadata["algo"] == "ppo"


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _flip_middle_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _foreign_zip(path: Path) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("notes.txt", "not a model")


def _wrong_algo(path: Path) -> None:
    meta_path = path.with_name(META_FILE)
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "algo": "sac"}))


@pytest.mark.parametrize(
    ("damage", "target", "error"),
    [
        (Path.unlink, MODEL_FILE, FileNotFoundError),
        (Path.unlink, META_FILE, FileNotFoundError),
        (Path.unlink, NORM_FILE, FileNotFoundError),
        (_truncate, MODEL_FILE, ValueError),
        (_flip_middle_byte, MODEL_FILE, ValueError),
        (_foreign_zip, MODEL_FILE, ValueError),
        (_wrong_algo, MODEL_FILE, ValueError),
        (_truncate, META_FILE, ValueError),
        (_truncate, NORM_FILE, ValueError),
    ],
    ids=[
        "no-zip", "no-json", "no-stats", "truncated-zip", "flipped-byte", "foreign-zip",
        "wrong-algo", "bad-json", "bad-stats",
    ],
)  # fmt: skip
def test_bad_files_raise_naming_the_file(
    model_copy: Path, damage: object, target: str, error: type[Exception]
) -> None:
    damage(model_copy / target)  # type: ignore[operator]
    with pytest.raises(error, match=re.escape(str(model_copy / target))):
        agents.load(model_copy)


def test_unknown_name_lists_the_shipped_models() -> None:
    with pytest.raises(FileNotFoundError, match="ppo_naive"):
        agents.load("no_such_operator")
    with pytest.raises(FileNotFoundError, match="nowhere/model.zip"):
        agents.load("nowhere/model.zip")
