"""Your own task end to end: demos → guides → env → benchmark.

1. Write demonstrations as CSV files (``t,x,y,z``, seconds and metres in the robot's base
   frame), the format a real robot's log is converted to. Here: four of the shipped demos
   of each shelf, plus four reaches of a new task, lifting the object 20 cm above the start.
2. Learn a guide library from the folder with ``pvf guides learn``, naming the guides.
3. Make the env on that library: every guide is a task.
4. Benchmark it with ``pvf benchmark --env-kwarg guides=...``.

Run: ``python own_task.py [--out DIR]`` (default: a temporary folder).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import pvf_gym  # noqa: F401  (registers pvf_gym/Cupboard-v0)
from pvf_gym.guides import DemoSet, load_demos, save_csv_folder
from pvf_gym.paths import asset_path

START = np.array([0.62, -0.40, 0.36])  # the shipped scene's wrist at home
LIFT = START + np.array([0.0, 0.0, 0.20])  # the new task's goal


def min_jerk(
    start: np.ndarray, goal: np.ndarray, duration: float, dt: float
) -> np.ndarray:
    """A minimum-jerk reach (Flash & Hogan 1985), (T, 3) positions at period ``dt``."""
    s = np.linspace(0.0, 1.0, int(round(duration / dt)) + 1)[:, None]
    return start + (goal - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def write_demos(folder: Path, per_task: int = 4) -> None:
    """``per_task`` shipped demos of each shelf and as many noisy lifts, one CSV per demo."""
    shipped = load_demos(asset_path("cupboard_demos.npz"))
    assert (
        shipped.tasks is not None
    )  # the shipped set carries its labels (unused to learn)
    shelves = [
        d
        for shelf in ("upper", "lower")
        for d in [
            t
            for t, task in zip(shipped.trajectories, shipped.tasks, strict=True)
            if task == shelf
        ][:per_task]
    ]
    rng = np.random.default_rng(0)
    lifts = [
        min_jerk(START, LIFT + rng.normal(0.0, 0.005, 3), 1.5 + 0.1 * j, shipped.dt)
        for j in range(per_task)
    ]
    trajectories = shelves + lifts
    times = [np.arange(len(d)) * shipped.dt for d in trajectories]
    save_csv_folder(
        folder, DemoSet(trajectories=trajectories, times=times, dt=shipped.dt)
    )


def pvf(*args: str) -> None:
    """Run one ``pvf`` command of this tutorial, echoing it."""
    print("$ pvf", " ".join(args), flush=True)
    entry = "import sys; from pvf_gym.cli import main; sys.exit(main())"
    subprocess.run([sys.executable, "-c", entry, *args], check=True)


def main(out: Path) -> None:
    write_demos(out / "demos")
    # The clusters are listed in order; here they are the upper shelf, the lower shelf and
    # the lift (the shipped demos come first in file order).
    # --components 3 fixes the mixture size instead of choosing it by cross-validation,
    # which keeps this tutorial quick.
    pvf(
        "guides",
        "learn",
        str(out / "demos"),
        "--names",
        "upper,lower,lift",
        "--components",
        "3",
        "--out",
        str(out / "mylib.npz"),
    )

    env = gym.make(
        "pvf_gym/Cupboard-v0", guides=str(out / "mylib.npz"), task="lift"
    )
    print("tasks:", env.unwrapped.tasks)
    obs, info = env.reset(seed=0)
    print("goal of 'lift':", np.round(info["goal_position"], 3))
    env.close()

    pvf(
        "benchmark",
        "--operators",
        "population",
        "--users",
        "1",
        "--episodes",
        "1",
        "--tasks",
        "lift",
        "--workers",
        "1",
        "--no-progress",
        "--env-kwarg",
        f"guides={out / 'mylib.npz'}",
        "--out",
        str(out / "bench"),
    )
    print((out / "bench" / "table.md").read_text())


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    if args.out is None:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
    else:
        main(args.out)
