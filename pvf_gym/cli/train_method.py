"""``pvf train-method``: train the learned arbitration (``assistance_method="learned"``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from pvf_gym.cli.errors import usage_error

PROG = "pvf train-method"
MAX_WALL_S = 5400.0
"""The issue's budget: at most 90 minutes of training on this machine."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be an integer >= 1")
    return value


def _wall_limit(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not 0.0 < value <= MAX_WALL_S:
        raise argparse.ArgumentTypeError(f"{value:g} must lie in (0, {MAX_WALL_S:g}] s (90 minutes)")
    return value


def add_parser(sub: Any) -> None:
    """Register the ``train-method`` subcommand."""
    from agents.arbitration import PEOPLE_SEED, TRAIN_SCENES

    p = sub.add_parser(
        "train-method",
        help="train the learned arbitration (assistance_method='learned') against people",
        description="PPO (stable-baselines3) whose action is the guides' arbitration at the "
        "operator rate, with people of the person model as operators on generated "
        "Shelves-v0 scenes. Writes OUT/arbitration.zip and OUT/record.json (settings and "
        "the learning curve) after every rollout; ship the zip as "
        "assets/methods/learned/arbitration.zip.",
    )
    # A bad flag is one line with exit 2, not argparse's usage block above its message.
    p.error = lambda message: usage_error(PROG, message)
    p.add_argument("--timesteps", type=_positive_int, default=2_000_000,
                   help="total operator steps over all copies")  # fmt: skip
    p.add_argument("--wall-limit", type=_wall_limit, default=MAX_WALL_S, metavar="SECONDS",
                   help="stop after this many seconds of training, at most 5400 (90 minutes)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of PPO and of the episodes")
    p.add_argument("--scene-seeds", default=f"{TRAIN_SCENES[0]}-{TRAIN_SCENES[-1]}",
                   help="Shelves-v0 scene seeds to train on (N, A-B or A,B,C); keep them apart "
                   "from the seeds you evaluate on (the results use 0-19)")  # fmt: skip
    p.add_argument("--n-goals", type=int, default=3, help="goals per training scene (2-5)")
    p.add_argument("--people-seed", type=int, default=PEOPLE_SEED,
                   help="root seed of the training people (the benchmark's people use --seed, 0)")  # fmt: skip
    p.add_argument("--n-envs", type=_positive_int, default=4, help="env copies stepped per rollout")
    p.add_argument("--out", type=Path, default=Path("runs/train-method"), help="output folder")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from pvf_gym.benchmark.family import parse_scene_seeds
    from pvf_gym.scene.family import N_GOALS

    try:
        seeds = parse_scene_seeds(args.scene_seeds)
    except ValueError as exc:
        usage_error(PROG, str(exc))
    lo, hi = N_GOALS
    if not lo <= args.n_goals <= hi:
        usage_error(PROG, f"--n-goals {args.n_goals}: must lie in [{lo}, {hi}]")
    if args.out.exists() and not args.out.is_dir():
        usage_error(PROG, f"--out {args.out}: exists and is not a folder")
    from agents.arbitration_training import MethodTraining, train_method

    config = MethodTraining(
        timesteps=args.timesteps, wall_limit_s=args.wall_limit, seed=args.seed,
        scene_seeds=seeds, n_goals=args.n_goals, people_seed=args.people_seed, n_envs=args.n_envs,
    )  # fmt: skip
    record = train_method(config, args.out, ["pvf", *sys.argv[1:]])
    last = record["curve"][-1] if record["curve"] else {}
    print(f"{record['timesteps_done']} steps in {record['wall_s']} s ({record['stopped']}); "
          f"last rollout: success {last.get('success', float('nan')):.2f}, "
          f"error {last.get('error_cm', float('nan')):.2f} cm, "
          f"effort {last.get('effort_Ns', float('nan')):.1f} N·s")  # fmt: skip
    print(f"wrote {args.out / 'arbitration.zip'} and {args.out / 'record.json'}")
    return 0
