"""Sweep the people's reliance r: guided tracking error and collisions, with and without guides.

    .venv/bin/python scripts/sweep_reliance.py [--reliance 0,0.25,0.5,0.75,1] [--users 6]
        [--episodes 2] [--workers 2] [--seed 0] [--env-kwarg KEY=VALUE ...]

The same people (``agents.make_person(seed=[seed, i])``: every parameter but r drawn from the
shipped population's ranges, the same at every r) do the same seeded episodes of every
task in every mode at each value of r. Printed per r and mode: the mean tracking error,
the share of trials with a collision, collision events per trial and success. r changes
nothing without guides (the felt force is then zero), so the "none" rows are the check that
the comparison is paired; with guides the error should fall as r rises.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from multiprocessing import get_context
from typing import Any

os.environ["OMP_NUM_THREADS"] = "1"
os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"
os.environ["NUMBA_NUM_THREADS"] = "1"

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.person import make_person
from pvf_gym.benchmark import run_episode
from pvf_gym.benchmark.measures import episode_measures
from pvf_gym.benchmark.operator import bind_operator
from pvf_gym.cli.benchmark import parse_env_kwargs

MODES = ("none", "single", "multi")
_ENVS: dict[str, Any] = {}


def _episodes(job: tuple[float, int, int, int, dict[str, Any]]) -> list[dict[str, Any]]:
    """Every episode of person ``index`` at reliance ``r``: one row per (mode, task, episode)."""
    reliance, index, episodes, seed, env_kwargs = job
    from pvf_gym.benchmark.runner import pin_threads

    pin_threads()
    rows = []
    for mode in MODES:
        if mode not in _ENVS:
            _ENVS[mode] = gym.make(pvf_gym.ENV_ID, assistance=mode, **env_kwargs)
        env = _ENVS[mode]
        person = make_person(seed=[seed, index], reliance=reliance, name=f"user{index}")
        bind_operator(person, env)
        for t, task in enumerate(env.unwrapped.tasks):
            for e in range(episodes):
                log = run_episode(
                    env,
                    person,
                    seed=int(np.random.SeedSequence([seed, index, t, e]).generate_state(1)[0]),
                    task=task,
                )
                m = episode_measures(log, mode)
                rows.append({"reliance": reliance, "mode": mode, "task": task, **m})
    return rows


def table(rows: Sequence[dict[str, Any]], values: Sequence[float]) -> str:
    """Mean error, collision share, collision events and success per reliance and mode."""
    lines = ["| reliance | mode | tracking error [cm] | trials with a collision [%] | "
             "collision events per trial | success [%] |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in values:
        for mode in MODES:
            sel = [row for row in rows if row["reliance"] == r and row["mode"] == mode]
            err = np.mean([row["tracking_error_cm"] for row in sel])
            coll = 100.0 * np.mean([bool(row["collided"]) for row in sel])
            events = np.mean([row["n_collisions"] for row in sel])
            success = 100.0 * np.mean([bool(row["success"]) for row in sel])
            lines.append(
                f"| {r:.2f} | {mode} | {err:.2f} | {coll:.0f} | {events:.1f} | {success:.0f} |"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep and print its table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reliance", default="0,0.25,0.5,0.75,1", help="comma-separated values of r")
    ap.add_argument("--users", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=2, help="episodes per user, task and mode")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    try:
        values = [float(v) for v in args.reliance.split(",") if v.strip()]
    except ValueError:
        ap.error(f"--reliance {args.reliance!r} must be comma-separated numbers in [0, 1]")
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        ap.error(f"--reliance {args.reliance!r} must be comma-separated numbers in [0, 1]")
    if args.users < 1 or args.episodes < 1 or args.workers < 1:
        ap.error("--users, --episodes and --workers must be >= 1")
    try:
        env_kwargs = parse_env_kwargs(args.env_kwarg)
    except ValueError as exc:
        ap.error(str(exc))
    jobs = [(r, i, args.episodes, args.seed, env_kwargs) for r in values for i in range(args.users)]
    if args.workers > 1:
        with get_context("spawn").Pool(args.workers) as pool:
            runs = pool.map(_episodes, jobs)
    else:
        runs = list(map(_episodes, jobs))
    rows = [row for run in runs for row in run]
    print(f"reliance sweep: {args.users} people x {args.episodes} episodes x every task, "
          f"seed {args.seed}, env kwargs {env_kwargs or '{}'}")  # fmt: skip
    print(table(rows, values))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
