"""A short training run: PPO on the env with ``pvf train``, then the model as an operator.

The budget here (2,048 steps) is a smoke run that shows every step of the pipeline in
about a minute; the shipped operators were trained in a human body after imitation of a
route teacher (``assets/operators/*/model.json`` holds their commands). Run:

    python train_operator.py [--out DIR] [--timesteps 2048]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import agents
import pvf_gym  # noqa: F401  (registers pvf_gym/Cupboard-v0)
from pvf_gym.benchmark import run_episode


def pvf(*args: str) -> None:
    """Run one ``pvf`` command of this tutorial, echoing it."""
    print("$ pvf", " ".join(args), flush=True)
    entry = "import sys; from pvf_gym.cli import main; sys.exit(main())"
    subprocess.run([sys.executable, "-c", entry, *args], check=True)


def main(out: Path, timesteps: int) -> None:
    run = out / "ppo_smoke"
    pvf(
        "train",
        "--algo",
        "ppo",
        "--assistance",
        "multi",
        "--timesteps",
        str(timesteps),
        "--n-envs",
        "1",
        "--vec-env",
        "dummy",
        "--net-arch",
        "32,32",
        "--hparam",
        "n_steps=512",
        "--hparam",
        "batch_size=64",
        "--eval-freq",
        "1000000",
        "--checkpoint-freq",
        "1000000",
        "--final-eval-episodes",
        "1",
        "--final-eval-modes",
        "multi",
        "--no-progress",
        "--out",
        str(run),
    )
    meta = json.loads((run / "model.json").read_text())
    print("model.json records:", sorted(meta))

    operator = agents.load(run)  # any model folder, as the shipped ones
    env = gym.make("pvf_gym/Cupboard-v0", assistance="multi")
    log = run_episode(env, operator, seed=0, task="upper")
    print(
        f"one episode in 'multi': success {log.success}, {log.duration:.2f} s, "
        f"tracking error {100 * float(np.mean(log.tracking_errors)):.2f} cm"
    )
    env.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--timesteps", type=int, default=2048)
    args = parser.parse_args()
    if args.out is None:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp), args.timesteps)
    else:
        main(args.out, args.timesteps)
