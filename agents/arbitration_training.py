"""``pvf train-method``: PPO on :class:`agents.arbitration.ArbitrationEnv`, with its curve.

Why PPO and these settings: the action is six bounded numbers at 50 Hz with a dense reward,
the setting SB3's PPO defaults were tuned for (Raffin et al., JMLR 22, 2021; the rl-zoo's
MuJoCo settings use 64-64 tanh networks like these). Two changes from the defaults, both
for the budget: rollouts of 512 steps per copy instead of 2048 so the curve has points
within minutes, and ``log_std_init=-1`` (σ ≈ 0.37) so exploration starts near θ = 0, the
paper's method, instead of at σ = 1 across the whole action box.

Everything is written as it comes: after every rollout the model (``arbitration.zip``) and
the record (``record.json``: settings, the curve, why training stopped) are replaced
atomically, so a run stopped at its wall limit, or killed, leaves the last rollout's policy.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents import arbitration
from agents.training_config import provenance
from pvf_gym.files import atomic_write

MODEL_FILE = "arbitration.zip"
RECORD_FILE = "record.json"


@dataclass(frozen=True)
class MethodTraining:
    """What one ``pvf train-method`` run trains on, and its budget."""

    timesteps: int = 2_000_000
    wall_limit_s: float = 5400.0
    seed: int = 0
    scene_seeds: tuple[int, ...] = arbitration.TRAIN_SCENES
    n_goals: int = 3
    people_seed: int = arbitration.PEOPLE_SEED
    n_envs: int = 4
    net_arch: tuple[int, ...] = (64, 64)
    hyperparameters: dict[str, float] = field(
        default_factory=lambda: {"learning_rate": 3e-4, "n_epochs": 5, "gamma": 0.99,
                                 "gae_lambda": 0.95, "log_std_init": -1.0}  # fmt: skip
    )

    def rollout_steps(self) -> int:
        """Steps per copy and rollout: 512, fewer for a run shorter than one rollout."""
        return max(8, min(512, self.timesteps // self.n_envs))


def _write_json(path: Path, obj: Any) -> None:
    with atomic_write(path) as fh:
        json.dump(obj, fh, indent=1)
        fh.write("\n")


def train_method(config: MethodTraining, out: Path, command: Sequence[str] = ()) -> dict[str, Any]:
    """Train, writing ``out/arbitration.zip`` and ``out/record.json`` after every rollout.

    Returns the record. torch is imported here only, with one thread (the machine's cores are
    the benchmark's).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    envs = DummyVecEnv([
        (lambda r=r: arbitration.ArbitrationEnv(config.scene_seeds, config.n_goals, config.people_seed, r))
        for r in range(config.n_envs)
    ])  # fmt: skip
    envs.seed(config.seed)
    hp = dict(config.hyperparameters)
    n_steps = config.rollout_steps()
    model = PPO(
        "MlpPolicy", envs, n_steps=n_steps, batch_size=min(256, n_steps * config.n_envs),
        learning_rate=hp["learning_rate"], n_epochs=int(hp["n_epochs"]), gamma=hp["gamma"],
        gae_lambda=hp["gae_lambda"], seed=config.seed, device="cpu", verbose=0,
        policy_kwargs={"net_arch": list(config.net_arch), "log_std_init": hp["log_std_init"]},
    )  # fmt: skip
    record: dict[str, Any] = {
        "command": list(command), "algo": "ppo", "config": asdict(config),
        "reward": {"success_bonus": arbitration.SUCCESS_BONUS, "error_unit_m": arbitration.ERROR_UNIT,
                   "force_unit_N": arbitration.FORCE_UNIT},  # fmt: skip
        "rollout_steps": n_steps, "provenance": provenance(), "curve": [], "stopped": "running",
    }
    start = time.monotonic()

    class Curve(BaseCallback):
        """Per rollout: the finished episodes' success, error, effort and return; stop at the wall limit."""

        def __init__(self) -> None:
            super().__init__()
            self.done: list[dict[str, float]] = []
            self.returns = np.zeros(config.n_envs)
            self.finished: list[float] = []

        def _on_step(self) -> bool:
            self.returns += self.locals["rewards"]
            for k, (info, end) in enumerate(zip(self.locals["infos"], self.locals["dones"], strict=True)):
                if end:
                    self.done.append(info.get("episode_measures", {}))
                    self.finished.append(float(self.returns[k]))
                    self.returns[k] = 0.0
            return time.monotonic() - start < config.wall_limit_s

        def _on_rollout_end(self) -> None:
            if self.done:
                point = {key: float(np.mean([d[key] for d in self.done if key in d]))
                         for key in ("success", "time_s", "error_cm", "effort_Ns")}  # fmt: skip
                point.update(episodes=len(self.done), ret=float(np.mean(self.finished)))
            else:
                point = {"episodes": 0}
            point.update(timesteps=int(self.num_timesteps), wall_s=round(time.monotonic() - start, 1))
            record["curve"].append(point)
            self.done, self.finished = [], []
            _save(model, record, out)

    model.learn(total_timesteps=config.timesteps, callback=Curve())
    elapsed = time.monotonic() - start
    record["stopped"] = "wall_limit" if elapsed >= config.wall_limit_s else "timesteps"
    record["timesteps_done"] = int(model.num_timesteps)
    record["wall_s"] = round(elapsed, 1)
    _save(model, record, out)
    envs.close()
    return record


def _save(model: Any, record: dict[str, Any], out: Path) -> None:
    """The model and the record, each replaced atomically (the zip through a temporary file)."""
    tmp = out / f".{MODEL_FILE}.{os.getpid()}.tmp.zip"
    model.save(tmp)
    os.replace(tmp, out / MODEL_FILE)
    _write_json(out / RECORD_FILE, record)
