"""``pvf guides add``: grow a guide library with new demonstrations, one at a time.

Each demo updates its most likely guide or creates a new one (the rule of
:mod:`pvf_gym.guides.grow`); one line per demo says which. ``--library`` names the
library to grow, rewritten atomically in place unless ``--out`` is given; a ``--library``
file that does not exist yet starts an empty library, so the first demo creates its first
guide. User errors (a missing or malformed file, a threshold outside [0, 1], no demos)
print one line naming the file or the flag and exit with status 2.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from pvf_gym.cli.errors import usage_error
from pvf_gym.text import count

_PROG = "pvf guides add"
UNITS = ("m", "cm", "mm")
"""``--units`` choices, the keys of :data:`pvf_gym.guides.demos.UNITS_PER_METRE`."""


def add_parser(guides_sub: Any) -> None:
    """Register ``add`` under ``pvf guides``."""
    p = guides_sub.add_parser(
        "add",
        help="grow a guide library: each new demo updates its most likely guide or creates one",
        description=(
            "Each demo updates its most likely guide or creates a new one (Raiola et al. 2018); "
            "one line per demo says which. A --library file that does not exist starts an "
            "empty library. The library is rewritten atomically, in place unless --out is given."
        ),
    )
    p.add_argument("demos", nargs="+", type=Path, metavar="DEMOS",
                   help=".npz demo sets, folders of t,x,y,z CSV files, or single CSV files, added in order")  # fmt: skip
    p.add_argument("--library", type=Path, required=True,
                   help="guide library (.npz) to grow; a file that does not exist starts an empty library")  # fmt: skip
    p.add_argument("--merge-threshold", type=float, default=0.3,
                   help="in [0, 1]: a demo whose best relative likelihood is below it creates a guide (0 merges all, 1 never merges; default 0.3)")  # fmt: skip
    p.add_argument("--out", type=Path, default=None,
                   help="write the grown library here instead of over --library")  # fmt: skip
    p.add_argument("--units", choices=UNITS, default="m",
                   help="unit of the demos' positions, converted to metres (default m)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seeds EM (default 0)")
    p.add_argument("--components", type=int, default=None,
                   help="GMM components of every created or refitted guide (default: leave-one-demo-out rule)")  # fmt: skip
    p.add_argument("--names", default=None, metavar="A,B",
                   help="names of the guides this run creates, in order of creation (default guide_<k>)")  # fmt: skip
    p.set_defaults(func=add_command)


def _usage_error(message: str) -> NoReturn:
    """A user error of this command (see :func:`pvf_gym.cli.errors.usage_error`)."""
    usage_error(_PROG, message)


def load_demo_sources(
    paths: list[Path], units: str = "m"
) -> tuple[list[NDArray[np.float64]], list[str], list[str] | None]:
    """Read every DEMOS argument: the demos in order, a label for each, and task labels.

    A ``.npz`` is a demo set, a folder holds ``t,x,y,z`` CSV files (read in name order,
    with its optional ``demoset.json``), any other file is one CSV demo. Positions are
    converted from ``units`` to metres and refused when no arm can have made them, as by
    ``pvf guides learn``. The task labels are returned only if every source carries them
    (evaluation only). Errors (ValueError, FileNotFoundError) name the file.
    """
    from pvf_gym.guides.demos import (
        DemoSet,
        _read_csv,
        check_plausible,
        convert_units,
        load_csv_folder,
        load_demos,
    )

    demos: list[NDArray[np.float64]] = []
    labels: list[str] = []
    tasks: list[str] | None = []
    for path in paths:
        if not path.exists():
            raise FileNotFoundError(
                f"{path} does not exist (give .npz demo sets, CSV folders or CSV files)"
            )
        if path.is_dir():
            demoset = load_csv_folder(path)
            names = [str(f) for f in demoset.files or sorted(path.glob("*.csv"))]
        elif path.suffix.lower() == ".npz":
            demoset = load_demos(path)
            names = [f"{path}[{j}]" for j in range(len(demoset))]
        else:
            t, x = _read_csv(path)
            dt = float(np.median(np.diff(t)))
            demoset = DemoSet([x], [t], dt, files=[path], source=path)
            names = [str(path)]
        demoset = convert_units(demoset, units)
        check_plausible(demoset, units)
        demos.extend(demoset.trajectories)
        labels.extend(names)
        tasks = None if tasks is None or demoset.tasks is None else tasks + demoset.tasks
    return demos, labels, tasks


def add_command(args: argparse.Namespace) -> int:
    """Check the flags, load, grow, print one line per demo, save atomically."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from pvf_gym.guides import GuideLibrary, cluster_purity
    from pvf_gym.guides.grow import grow_library

    threshold = args.merge_threshold
    if not (math.isfinite(threshold) and 0.0 <= threshold <= 1.0):
        _usage_error(f"--merge-threshold must lie in [0, 1], got {threshold!r}")
    if args.components is not None and args.components < 1:
        _usage_error(f"--components must be >= 1, got {args.components}")
    out = args.out if args.out is not None else args.library
    for flag, path in (("--library", args.library), ("--out", out)):
        if path.suffix != ".npz":
            _usage_error(f"{flag} {path}: guide library files must end in .npz")
    new_names: list[str] = []
    if args.names is not None:
        new_names = [n.strip() for n in args.names.split(",")]
        if not all(n and not any(c.isspace() for c in n) for n in new_names):
            _usage_error(
                f"--names {args.names!r}: names must be non-empty, comma-separated, no spaces"
            )
    try:
        demos, labels, tasks = load_demo_sources(args.demos, args.units)
    except (FileNotFoundError, ValueError) as exc:
        _usage_error(str(exc))
    if not demos:
        _usage_error(f"no demonstrations in {', '.join(map(str, args.demos))}")
    library = None
    if args.library.exists():
        try:
            library = GuideLibrary.load(args.library)
        except (FileNotFoundError, ValueError) as exc:
            _usage_error(str(exc))
    start = time.perf_counter()
    try:
        grown, reports = grow_library(
            demos,
            library,
            threshold,
            args.seed,
            new_names=new_names,
            n_components=args.components,
        )
    except ValueError as exc:
        _usage_error(str(exc))
    seconds = time.perf_counter() - start
    before = (
        "an empty library"
        if library is None
        else f"{args.library} ({count(len(library), 'guide')})"
    )
    print(f"{count(len(demos), 'demo')} added to {before} in {seconds:.2f} s:")
    for report, label in zip(reports, labels, strict=True):
        print(f"  {report.describe(label)}")
    if tasks is not None:
        guide_of = [grown.names.index(r.guide) for r in reports]
        print(
            f"purity of the assignments against the demo sets' tasks: {100 * cluster_purity(guide_of, tasks):.0f} %"
        )
    path = grown.save(out)
    print(f"library: {path} ({count(len(grown), 'guide')}: {', '.join(grown.names)})")
    return 0
