"""``pvf demos record``: kinesthetic teaching of each task of a scene by a scripted teacher."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from pvf_gym.guides import save_csv_folder, save_demos
from pvf_gym.text import count


def add_parser(sub: Any) -> None:
    """Register ``demos`` and its ``record`` subcommand."""
    p = sub.add_parser("demos", help="record demonstrations")
    demos_sub = p.add_subparsers(dest="demos_command", required=True, metavar="ACTION")
    rec = demos_sub.add_parser(
        "record", help="a scripted teacher demonstrates each task of the scene in 'none' mode"
    )
    rec.add_argument("--xml-file", type=Path, default=None,
                     help="scene MJCF whose goal_<task> sites are demonstrated (default: shipped)")  # fmt: skip
    rec.add_argument(
        "--per-task", type=int, default=10, help="demonstrations per task (default 10)"
    )
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--out", type=Path, default=Path("runs/demos/cupboard_demos.npz"),
                     help="NPZ demo set to write (default runs/demos/cupboard_demos.npz)")  # fmt: skip
    rec.add_argument(
        "--csv", type=Path, default=None, help="also write one t,x,y,z CSV per demo here"
    )
    rec.set_defaults(func=record)


def record(args: argparse.Namespace) -> int:
    """Record, save, and print a one-line summary per task."""
    from agents.teacher import record_demonstrations

    if args.per_task < 1:
        raise SystemExit(f"pvf demos record: --per-task must be >= 1, got {args.per_task}")
    try:
        demos = record_demonstrations(
            per_task=args.per_task, seed=args.seed, xml_file=args.xml_file
        )
    except (ValueError, FileNotFoundError) as exc:
        print(f"pvf demos record: {exc}", file=sys.stderr)
        return 2
    path = save_demos(args.out, demos.trajectories, demos.dt, tasks=demos.tasks, meta=demos.meta)
    for task in sorted(set(demos.tasks or [])):
        lengths = [
            len(t) * demos.dt
            for t, k in zip(demos.trajectories, demos.tasks or [], strict=True)
            if k == task
        ]
        print(
            f"{task:>6}: {count(len(lengths), 'demo')}, {min(lengths):.2f}-{max(lengths):.2f} s "
            f"at {1 / demos.dt:.0f} Hz"
        )
    print(f"demo set: {path}")
    if args.csv is not None:
        files = save_csv_folder(args.csv, demos)
        print(f"CSV files: {len(files)} in {args.csv}")
    return 0
