"""``pvf operators eval``: a quick sanity table of every operator in every assistance mode."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.benchmark.design import OperatorSpec, make_design
from pvf_gym.control import ASSISTANCE_MODES
from pvf_gym.text import count


def add_parser(sub: Any) -> None:
    """Register ``operators`` and its ``eval`` subcommand."""
    p = sub.add_parser("operators", help="evaluate the synthetic operators")
    ops_sub = p.add_subparsers(dest="operators_command", required=True, metavar="ACTION")
    ev = ops_sub.add_parser(
        "eval", help="each scripted and shipped operator, each mode, a few seeded episodes"
    )
    ev.add_argument("--episodes", type=int, default=3, help="episodes per operator, task and mode")
    ev.add_argument("--users", type=int, default=4, help="scripted population members to include")
    ev.add_argument("--seed", type=int, default=0, help="seed of the population and the episodes")
    ev.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help=f"worker processes (default: one per CPU, {os.cpu_count() or 1} here)")  # fmt: skip
    ev.add_argument(
        "--out", type=Path, default=Path("runs/operators-eval"), help="folder for episodes.csv"
    )
    ev.set_defaults(func=evaluate)  # fmt: skip


def all_operators(users: int, seed: int) -> list[OperatorSpec]:
    """The population, the two special users and every shipped trained operator."""
    import agents

    specs = [OperatorSpec(f"user{i}", "agents:population_member", {"index": i, "n": users, "seed": seed})
             for i in range(users)]  # fmt: skip
    specs += [
        OperatorSpec("naive", "agents:make_naive"),
        OperatorSpec("mind_changer", "agents:make_mind_changer"),
    ]
    specs += [OperatorSpec(name, "agents:load", {"name": name}) for name in agents.available()]
    return specs


def evaluate(args: argparse.Namespace) -> int:
    """Run the design (resumable like the benchmark) and print one row per operator × mode."""
    from pvf_gym.benchmark.results import read_episodes
    from pvf_gym.benchmark.runner import check_env, run_design

    if args.episodes < 1 or args.users < 0 or args.workers < 1:
        print("pvf operators eval: --episodes and --workers must be >= 1, --users >= 0 (got "
              f"{args.episodes}, {args.workers}, {args.users})", file=sys.stderr)  # fmt: skip
        return 2
    specs = all_operators(args.users, args.seed)
    tasks = check_env({}, ASSISTANCE_MODES[0])
    design = make_design(specs, tasks, ASSISTANCE_MODES, args.episodes, args.seed)
    if not run_design(args.out, design, specs, args.workers):
        print(f"stopped; rerun to resume ({args.out / 'episodes.csv'})")
        return 130
    rows = read_episodes(args.out / "episodes.csv")
    names = [spec.name for spec in specs]
    print("\n".join(table_lines(rows, names, len(tasks), args.episodes)))
    print(f"episodes in {args.out / 'episodes.csv'}")
    return 0


def table_lines(
    rows: Sequence[dict[str, Any]], operators: Sequence[str], n_tasks: int, episodes: int
) -> list[str]:
    """The sanity table: per operator and mode, success, time, error and collisions per trial.

    ``rows`` are ``episodes.csv`` rows; each cell is the mean over the ``n_tasks`` ×
    ``episodes`` trials of that operator and mode.
    """
    lines = [
        f"{'operator':<14} {'mode':<7} {'success':>8} {'time [s]':>9} {'error [cm]':>11} "
        f"{'collisions / trial':>19}"
    ]
    for name in operators:
        for mode in ASSISTANCE_MODES:
            sel = [r for r in rows if r["user"] == name and r["mode"] == mode]
            success = 100 * np.mean([r["success"] for r in sel])
            time_s = np.mean([r["time_s"] for r in sel])
            error = np.mean([r["tracking_error_cm"] for r in sel])
            collisions = np.mean([r["n_collisions"] for r in sel])
            lines.append(
                f"{name:<14} {mode:<7} {success:>7.0f}% {time_s:>9.2f} {error:>11.2f} "
                f"{collisions:>19.2f}"
            )
    trials = count(n_tasks * episodes, "trial")
    lines.append(
        f"each row: the mean over {count(n_tasks, 'task')} × {count(episodes, 'episode')} = {trials}"
    )
    return lines
