"""``pvf guides import``, ``ends`` and ``check``: GMMs from elsewhere, their end points, their scene.

``import`` makes a library from GMM files directly, one guide per file
(:mod:`pvf_gym.guides.gmm_files`), in metres and placed by ``--transform``
(:mod:`pvf_gym.placement`). ``ends`` writes each guide's end point as a goals file
(:mod:`pvf_gym.scene.goals`), the input of ``pvf scene new``. ``check`` says for each guide
whether its end lies at a goal of a scene's tasks, by the rule ``gym.make`` applies
(:func:`pvf_gym.envs.tasks.check_guides_belong`). User errors are one line, exit status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.cli.errors import usage_error
from pvf_gym.text import count

UNITS = ("mm", "cm", "m")
"""``--units`` choices, the keys of :data:`pvf_gym.guides.demos.UNITS_PER_METRE`."""
FORMATS = ("graiola", "npz")
"""``--format`` choices, the keys of :data:`pvf_gym.guides.gmm_files.READERS`."""


def add_parsers(guides_sub: Any) -> None:
    """Register ``import``, ``ends`` and ``check`` under ``pvf guides``."""
    imp = guides_sub.add_parser(
        "import",
        help="make a guide library from GMM files directly, one guide per file",
        description="One guide per GMM file, no demos sampled: the library's GMR conditions "
        "each file's mixture. Priors within 1e-3 of summing to 1 are renormalised.",
    )
    imp.add_argument("files", nargs="+", type=Path, metavar="FILE", help="GMM files, one per guide")
    imp.add_argument("--format", choices=FORMATS, default=None,
                     help="graiola: the authors' text format (K D 0 0, then per component a prior "
                     "line, the mean and the covariance, phase first); npz: arrays priors (K,), "
                     "means (K, 4), covariances (K, 4, 4). Default: npz for .npz files, else graiola")  # fmt: skip
    imp.add_argument("--out", type=Path, required=True, help="library to write (.npz)")
    imp.add_argument("--names", default=None, metavar="A,B,C",
                     help="one name per file, in order (default: the file names without suffix)")  # fmt: skip
    imp.add_argument("--units", choices=UNITS, default="m",
                     help="unit of the files' positions, converted to metres (default m)")  # fmt: skip
    imp.add_argument("--transform", default=None, metavar="DX,DY,DZ[,YAW_DEG]",
                     help="place the guides in the scene's frame: a translation in metres, then "
                     "a rotation about z through the guides' common start (degrees)")  # fmt: skip
    imp.set_defaults(func=import_command)

    ends = guides_sub.add_parser(
        "ends", help="write each guide's end point as name,x,y,z (the input of pvf scene new)"
    )
    ends.add_argument("library", type=Path, help="guide library (.npz or .json)")
    ends.add_argument("--out", type=Path, required=True, help="goals file to write (.csv)")
    ends.set_defaults(func=ends_command)

    check = guides_sub.add_parser(
        "check", help="say for each guide whether its end lies at a goal of a scene's tasks"
    )
    check.add_argument("library", type=Path, help="guide library (.npz or .json)")
    check.add_argument("--xml-file", type=Path, default=None,
                       help="MJCF scene (default: the shipped cupboard); exit status 1 if no "
                       "guide ends within 5 cm of a goal, the library gym.make refuses")  # fmt: skip
    check.set_defaults(func=check_command)


def import_command(args: argparse.Namespace) -> int:
    """Read, convert, place, name and save the library; one line per renormalisation."""
    from pvf_gym.cli.guides import parse_names
    from pvf_gym.guides.gmm_files import import_library
    from pvf_gym.placement import parse_transform

    prog = "pvf guides import"
    if args.out.suffix != ".npz":
        usage_error(prog, f"--out {args.out}: guide library files must end in .npz")
    missing = [str(f) for f in args.files if not f.is_file()]
    if missing:
        usage_error(prog, f"GMM file {missing[0]} does not exist")
    fmt = args.format or ("npz" if all(f.suffix == ".npz" for f in args.files) else "graiola")
    try:
        names = parse_names(args.names) if args.names is not None else None
        if names is not None and len(names) != len(args.files):
            raise ValueError(f"--names {args.names!r}: {count(len(names), 'name')} for "
                             f"{count(len(args.files), 'file')}; give one name per file")  # fmt: skip
        transform = parse_transform(args.transform) if args.transform is not None else None
        library, notes = import_library(args.files, fmt, names, args.units, transform)
        library.save(args.out)
    except (ValueError, OSError) as exc:
        usage_error(prog, str(exc))
    for note in notes:
        print(note)
    starts, _, _ = library.evaluate(np.zeros(len(library)))
    ends, _, _ = library.evaluate(np.ones(len(library)))
    print(
        f"{count(len(library), 'guide')} from {count(len(args.files), f'{fmt} file')} → {args.out}"
    )
    for name, gmm, a, b in zip(library.names, library.gmms, starts, ends, strict=True):
        print(f"  {name}: K = {gmm.n_components}, start {np.round(a, 3).tolist()}, "
              f"end {np.round(b, 3).tolist()} m")  # fmt: skip
    return 0


def _library(path: Path, prog: str) -> Any:
    """The guide file at ``path``, or one line and exit status 2."""
    from pvf_gym.guides import load_guides

    try:
        return load_guides(path)
    except (ValueError, OSError) as exc:
        usage_error(prog, str(exc))


def guide_ends(library: Any) -> dict[str, np.ndarray]:
    """Each guide's end point (its mean at phase 1), by name (m)."""
    ends, _, _ = library.evaluate(np.ones(len(library.names)))
    return {name: ends[i].copy() for i, name in enumerate(library.names)}


def ends_command(args: argparse.Namespace) -> int:
    """Write the goals file of the library's guide ends."""
    from pvf_gym.scene.goals import write_goals

    prog = "pvf guides ends"
    if args.out.suffix.lower() != ".csv":
        usage_error(prog, f"--out {args.out}: the goals file must end in .csv")
    ends = guide_ends(_library(args.library, prog))
    try:
        write_goals(args.out, ends)
    except OSError as exc:
        usage_error(prog, f"--out {args.out}: {exc}")
    print(f"{count(len(ends), 'goal')} ({', '.join(ends)}) → {args.out}")
    return 0


def check_command(args: argparse.Namespace) -> int:
    """One line per guide: the nearest goal, its distance and whether the guide ends there."""
    from pvf_gym.cli.guides import scene_goals
    from pvf_gym.envs.tasks import GOAL_MATCH_DISTANCE, nearest_goal
    from pvf_gym.paths import asset_path

    prog = "pvf guides check"
    xml = args.xml_file if args.xml_file is not None else asset_path("cupboard.xml")
    library = _library(args.library, prog)
    try:
        goals = scene_goals(xml)
    except (ValueError, OSError) as exc:
        usage_error(prog, str(exc))
    if not goals:
        print(f"{xml.name} defines no goal sites: the guides' own end points serve as goals")
        return 0
    off = 0
    for name, end in guide_ends(library).items():
        goal, dist = nearest_goal(end, goals)
        ok = dist <= GOAL_MATCH_DISTANCE
        off += not ok
        verdict = (
            "at its goal" if ok else f"NOT at a goal (more than {100 * GOAL_MATCH_DISTANCE:.0f} cm)"
        )
        print(f"  {name}: ends {100 * dist:.1f} cm from goal_{goal}: {verdict}")
    n = len(library.names)
    print(f"{n - off} of {count(n, 'guide')} end at a goal of {xml.name}")
    if off == n:
        print(f"gym.make refuses this library on {xml.name}: it was made for another scene "
              "(give that scene as xml_file=)")  # fmt: skip
        return 1
    if off:
        print("the others are tasks of their own, with their end points as goals")
    return 0
