"""Training never reads the guides: two ``pvf train --modes none`` runs, same seeds, one with
the shipped library and one with its guides bent 4 cm mid-route (ends unchanged), give
identical policy parameters, observation statistics, pre-training (the route teacher
plans from the scene), learning curves and evaluations (only the tracking error, measured
against the guides, may differ). The env's own reward,
which measures progress along the guide, does differ between the two libraries: the
human body's cost is what keeps the guides out."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO, SAC

import pvf_gym
from pvf_gym.cli import main


def bent_library_file(path: Path, bend: float = 0.04) -> Path:
    """The shipped guides as splines through their means, bent ``bend`` m mid-route (JSON)."""
    env = gym.make(pvf_gym.ENV_ID)
    guides = []
    for name, rail in zip(env.unwrapped.tasks, env.unwrapped.rails, strict=True):
        pts = rail[:: max(1, len(rail) // 8)].copy()
        pts[0], pts[-1] = rail[0], rail[-1]
        pts[len(pts) // 2] += np.array([-bend, 0.0, bend])
        guides.append({"name": name, "via_points": pts.tolist(), "tube_std": 0.02})
    record = {"format_version": 1, "units": "m", "kind": "spline", "guides": guides}
    path.write_text(json.dumps(record))
    return path


def train(out: Path, algo: str, extra: list[str]) -> dict[str, Any]:
    budget = ["--timesteps", "1024", "--eval-freq", "1024", "--hparam", "n_steps=256", "--hparam", "batch_size=128",
              "--hparam", "n_epochs=2"] if algo == "ppo" else [
              "--timesteps", "600", "--eval-freq", "600", "--hparam", "learning_starts=200", "--hparam",
              "batch_size=64"]  # fmt: skip
    argv = ["train", "--algo", algo, "--modes", "none", "--env-ids", pvf_gym.ENV_ID,
            "--n-envs", "2", "--vec-env", "dummy", "--max-episode-steps", "120", *budget,
            "--curve-episodes", "1", "--final-eval-episodes", "1",
            "--final-eval-modes", "none", "--no-progress", "--seed", "3", "--out", str(out),
            "--pretrain-episodes", "2", "--dagger-rounds", "1",
            *extra]  # fmt: skip
    assert main(argv) == 0
    return json.loads((out / "model.json").read_text())


def without_tracking(evaluation: dict[str, Any]) -> dict[str, Any]:
    scenes = json.loads(json.dumps(evaluation["scenes"]))
    for scene in scenes.values():
        for mode in scene.values():
            for task in mode.values():
                task.pop("mean_tracking_error_m")
    return scenes


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_runs_with_bent_guides_give_identical_policies(
    tmp_path: Path, algo: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bent = bent_library_file(tmp_path / "bent.json")
    shipped = gym.make(pvf_gym.ENV_ID, assistance="none")
    other = gym.make(pvf_gym.ENV_ID, assistance="none", guides=str(bent))
    assert np.abs(np.array(shipped.unwrapped.rails) - np.array(other.unwrapped.rails)).max() > 0.02
    env_rewards = []
    for env in (shipped, other):
        env.reset(seed=0, options={"task": "upper"})
        env_rewards.append([env.step(np.array([0.3, 0.2, 0.4]))[1] for _ in range(30)])
    assert env_rewards[0] != env_rewards[1], "the env's reward reads the guides"

    a = train(tmp_path / "a", algo, [])
    b = train(tmp_path / "b", algo, ["--env-kwarg", f"guides={str(bent)!r}"])
    assert b["config"]["env_kwargs"] == {"guides": str(bent)}
    cls = {"ppo": PPO, "sac": SAC}[algo]
    pa = cls.load(str(tmp_path / "a" / "model.zip")).policy.state_dict()
    pb = cls.load(str(tmp_path / "b" / "model.zip")).policy.state_dict()
    assert pa.keys() == pb.keys()
    for key in pa:
        assert np.array_equal(pa[key].numpy(), pb[key].numpy()), key
    if algo == "ppo":
        with np.load(tmp_path / "a" / "vecnormalize.npz") as na, \
                np.load(tmp_path / "b" / "vecnormalize.npz") as nb:  # fmt: skip
            assert np.array_equal(na["mean"], nb["mean"]) and np.array_equal(na["var"], nb["var"])
    assert a["learning_curve"] == b["learning_curve"] and a["learning_curve"]
    assert without_tracking(a["evaluation"]) == without_tracking(b["evaluation"])
    assert a["body"] == b["body"] and a["scenes"] == [pvf_gym.ENV_ID]
    rounds = [{k: v for k, v in r.items()} for r in a["pretraining"]["rounds"]]
    assert rounds == b["pretraining"]["rounds"] and len(rounds) == 2

    # Trained on Cupboard-v0 only: the benchmark refuses it on another scene in one line.
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        main(["benchmark", "--operators", f"mine=agents:load?name={tmp_path / 'a'}", "--env-id",
              "pvf_gym/Fork-v0", "--episodes", "1", "--out", str(tmp_path / "bench"),
              "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert stop.value.code == 2 and len(err.splitlines()) == 1
    assert "trained on the scenes ['cupboard.xml'], not on 'fork_cupboard.xml'" in err


def test_bad_body_flags_are_one_line_with_status_2(capsys: pytest.CaptureFixture[str]) -> None:
    for argv, message in (
        (["--modes", "none", "--vec-env", "native"], "needs --body limits"),
        (["--modes", "none", "--person", "stiffness=3"], "unknown person parameter 'stiffness'"),
        (["--modes", "none", "--effort-weight", "-1"], "effort_weight=-1.0 must be"),
        (["--modes", "none", "--n-envs", "2"], "n_envs=2 < 4 scenes"),
        (["--modes", "none", "--env-ids", "pvf_gym/Nope-v0"], "unknown env ids"),
    ):
        with pytest.raises(SystemExit) as stop:
            main(["train", "--algo", "ppo", *argv, "--out", "/nonexistent/never"])
        err = capsys.readouterr().err.strip()
        assert stop.value.code == 2 and message in err, (argv, err)
        assert len(err.splitlines()) == 1 or "usage:" in err
