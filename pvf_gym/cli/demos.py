"""``pvf demos record``: kinesthetic teaching of each task of a scene, in "none".

By default the demonstrators are people of the person model (:mod:`agents.demonstrators`),
as every shipped scene's demos are: the paper's guides were learned from its users' own
demonstrations (Section VI.A), so a user's scene gets guides from the same kind of people
who will use them. ``--demonstrators teacher`` records the scripted teacher
(:mod:`agents.teacher`) instead, a careful operator that follows the scene's geometric
reference route at 500 Hz, kept for tests and comparisons.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from pvf_gym.guides import DemoSet, save_csv_folder, save_demos
from pvf_gym.text import count

DEMONSTRATORS = ("people", "teacher")
"""Who ``pvf demos record`` records (``--demonstrators``); the first is the default."""
TEACHER_PER_TASK = 10
"""The scripted teacher's default demos per task: its demos barely differ, so few suffice."""


def add_parser(sub: Any) -> None:
    """Register ``demos`` and its ``record`` subcommand."""
    p = sub.add_parser("demos", help="record demonstrations")
    demos_sub = p.add_subparsers(dest="demos_command", required=True, metavar="ACTION")
    rec = demos_sub.add_parser(
        "record", help="people of the person model (or the scripted teacher) demonstrate each "
                       "task of the scene in 'none' mode",
    )  # fmt: skip
    rec.add_argument("--xml-file", type=Path, default=None,
                     help="scene MJCF whose goal_<task> sites are demonstrated (default: shipped)")  # fmt: skip
    rec.add_argument("--demonstrators", choices=DEMONSTRATORS, default=DEMONSTRATORS[0],
                     help="people of the person model, as the shipped demos (default), or the "
                          "scripted teacher")  # fmt: skip
    rec.add_argument("--per-task", type=int, default=None,
                     help="demonstrations per task (default: 40 by people, 10 by the teacher)")  # fmt: skip
    rec.add_argument("--per-person", type=int, default=None,
                     help="demos each person gives of each task (people only; default 2)")  # fmt: skip
    rec.add_argument("--seed", type=int, default=None,
                     help="seed of the demonstrators (default: 7001 for people, apart from the "
                          "benchmark's users; 0 for the teacher)")  # fmt: skip
    rec.add_argument("--out", type=Path, default=Path("runs/demos/cupboard_demos.npz"),
                     help="NPZ demo set to write (default runs/demos/cupboard_demos.npz)")  # fmt: skip
    rec.add_argument(
        "--csv", type=Path, default=None, help="also write one t,x,y,z CSV per demo here"
    )
    rec.set_defaults(func=record)


def _record(args: argparse.Namespace) -> DemoSet:
    """The demo set of ``args.demonstrators``, each default filled in from its own module."""
    if args.demonstrators == "teacher":
        from agents.teacher import record_demonstrations

        if args.per_person is not None:
            raise ValueError("--per-person is for --demonstrators people only")
        per_task = TEACHER_PER_TASK if args.per_task is None else args.per_task
        seed = 0 if args.seed is None else args.seed
        return record_demonstrations(per_task=per_task, seed=seed, xml_file=args.xml_file)
    from agents import demonstrators

    per_task = demonstrators.DEMOS_PER_TASK if args.per_task is None else args.per_task
    per_person = demonstrators.DEMOS_PER_PERSON if args.per_person is None else args.per_person
    seed = demonstrators.DEMONSTRATOR_SEED if args.seed is None else args.seed
    return demonstrators.record_demonstrations(
        per_task=per_task, seed=seed, xml_file=args.xml_file, per_person=per_person
    )


def record(args: argparse.Namespace) -> int:
    """Record, save, and print a one-line summary per task."""
    for flag in ("per_task", "per_person"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            name = flag.replace("_", "-")
            print(f"pvf demos record: --{name} must be >= 1, got {value}", file=sys.stderr)
            return 2
    from agents.teacher import DemonstrationError

    try:
        demos = _record(args)
    except (ValueError, FileNotFoundError, DemonstrationError) as exc:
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
    print(f"demo set: {path} (recorded by {args.demonstrators})")
    if args.csv is not None:
        files = save_csv_folder(args.csv, demos)
        print(f"CSV files: {len(files)} in {args.csv}")
    return 0
