"""``pvf scene new``: a self-contained scene around goal points (:mod:`pvf_gym.scene.generate`).

The goals come from a goals file (``name,x,y,z``, e.g. from ``pvf guides ends``); the start
is ``--start`` or the common start of ``--guides``; ``--transform`` places goals and start
as ``pvf guides import --transform`` places guides. User errors, an unreachable goal among
them, are one line with exit status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.cli.errors import usage_error

_PROG = "pvf scene new"
ARMS = ("iiwa14", "arm6")
"""``--arm`` choices, the keys of :data:`pvf_gym.scene.generate.ARMS`."""
KINDS = ("boards", "shelves", "compartments")
"""``--kind`` choices, :data:`pvf_gym.scene.generate.KINDS`."""
COMMON_START = 0.05
"""Guides whose starts spread wider than this (m) have no common start to default to."""


def add_parser(sub: Any) -> None:
    """Register ``scene`` and its ``new`` subcommand."""
    p = sub.add_parser("scene", help="make a scene from goal points")
    scene_sub = p.add_subparsers(dest="scene_command", required=True, metavar="ACTION")
    new = scene_sub.add_parser(
        "new", help="write a self-contained MJCF scene with boards, shelves or compartments at the goals",
        description="Boards (or shelves, or compartments) under each goal, goal and place sites, "
        "the start and the home pose by the package's IK; the arm is inlined, so the file "
        "loads from any folder. A goal out of reach is named with the nearest reachable point.",
    )  # fmt: skip
    new.add_argument("--goals", type=Path, required=True,
                     help="goals file: header name,x,y,z, one goal a line, metres (pvf guides ends writes one)")  # fmt: skip
    new.add_argument("--out", type=Path, required=True, help="scene file to write (.xml)")
    new.add_argument("--start", default=None, metavar="X,Y,Z",
                     help="wrist at the home pose, m (default: the common start of --guides)")  # fmt: skip
    new.add_argument("--arm", choices=ARMS, default="iiwa14", help="the arm (default iiwa14)")
    new.add_argument("--kind", choices=KINDS, default="boards",
                     help="open boards, shelves (boards between side walls and a back) or "
                     "compartments (shelves with a ceiling over each board); default boards")  # fmt: skip
    new.add_argument("--guides", type=Path, default=None,
                     help="guide library whose common start is the default --start")  # fmt: skip
    new.add_argument("--transform", default=None, metavar="DX,DY,DZ[,YAW_DEG]",
                     help="place goals and start as pvf guides import --transform places guides: "
                     "a translation in metres, then a rotation about z through the start")  # fmt: skip
    new.set_defaults(func=new_command)


def _guides_start(path: Path) -> np.ndarray:
    """The common start of a guide library's guides, or ValueError when they have none."""
    from pvf_gym.guides import load_guides

    guides = load_guides(path)
    starts, _, _ = guides.evaluate(np.zeros(len(guides.names)))
    start = starts.mean(axis=0)
    spread = float(np.linalg.norm(starts - start, axis=1).max())
    if spread > COMMON_START:
        raise ValueError(
            f"--guides {path}: the guides' starts lie up to {100 * spread:.1f} cm from their "
            f"mean, more than {100 * COMMON_START:.0f} cm: they share no start; give --start X,Y,Z"
        )
    return start


def new_command(args: argparse.Namespace) -> int:
    """Read the goals and the start, place them, write the scene, report it."""
    from pvf_gym.placement import parse_point, parse_transform
    from pvf_gym.scene.generate import write_scene
    from pvf_gym.scene.goals import read_goals

    try:
        goals = read_goals(args.goals)
        if args.start is not None:
            start = parse_point(args.start, "--start")
        elif args.guides is not None:
            start = _guides_start(args.guides)
        else:
            raise ValueError("give --start X,Y,Z (the wrist at home, m) or --guides lib.npz "
                             "(whose common start is the default)")  # fmt: skip
        if args.transform is not None:
            place = parse_transform(args.transform)
            goals = {n: place.apply(g, start) for n, g in goals.items()}
            start = place.apply(start, start)
        report = write_scene(goals, args.out, start, args.arm, args.kind)
    except (ValueError, OSError) as exc:
        usage_error(_PROG, str(exc))
    print(f"{args.out}: {args.arm}, {args.kind} for {len(goals)} goals ({', '.join(goals)}), "
          f"start {np.round(report.start, 3).tolist()} m")  # fmt: skip
    print(f"  home pose (IK): {np.round(report.home_qpos, 4).tolist()} rad, "
          f"{100 * report.home_clearance:.1f} cm clear of the furniture")  # fmt: skip
    for name, dist in report.goal_clearances.items():
        print(f"  goal {name}: reached by IK, {100 * dist:.1f} cm clear")
    print(f"use it with: --env-kwarg xml_file={args.out}")
    return 0
