"""``pvf guides learn``: demos → DTW → clustering → GMM (EM) → GMR guide library."""

from __future__ import annotations

import argparse
import os
import string
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from pvf_gym.cli.errors import usage_error
from pvf_gym.text import count

if TYPE_CHECKING:  # the guides package is imported only when a command runs: fast `pvf -h`
    from pvf_gym.guides.demos import DemoSet

FloatArray = NDArray[np.float64]
UNITS = ("m", "cm", "mm")
"""``--units`` choices, the keys of :data:`pvf_gym.guides.demos.UNITS_PER_METRE`."""


def add_parser(sub: Any) -> None:
    """Register ``guides`` and its ``learn`` subcommand."""
    p = sub.add_parser("guides", help="learn, grow, import and check guide libraries")
    guides_sub = p.add_subparsers(dest="guides_command", required=True, metavar="ACTION")
    learn = guides_sub.add_parser(
        "learn", help="learn a guide library from an NPZ demo set or a folder of t,x,y,z CSV files"
    )
    learn.add_argument("source", type=Path, help="demo set (.npz) or folder of CSV files")
    learn.add_argument("--out", type=Path, default=Path("runs/guides/cupboard_guides.npz"),
                       help="library to write (.npz); the shipped one is assets/cupboard_guides.npz")  # fmt: skip
    learn.add_argument(
        "--clusters", type=int, default=None, help="number of guides (default: automatic)"
    )
    learn.add_argument(
        "--components", type=int, default=None, help="GMM components per guide (default: LOO)"
    )
    learn.add_argument("--seed", type=int, default=0)
    learn.add_argument(
        "--figure", type=Path, default=None, help="PNG to write (default: beside --out)"
    )
    learn.add_argument("--keep-names", action="store_true",
                       help="keep guide_0.. names instead of naming guides after the cupboard goals")  # fmt: skip
    learn.add_argument(
        "--names",
        default=None,
        metavar="A,B,C",
        help="one name per cluster, in the cluster order printed (overrides goal naming)",
    )
    learn.add_argument(
        "--names-from-files",
        action="store_true",
        help="name each cluster after the file-name prefix its CSV demos share (high_3.csv -> "
        "high); an error if they do not. Without a naming flag, the guides are named after "
        "the scene's goal sites if unambiguous, else after the file names if unambiguous, "
        "else guide_0..",
    )
    learn.add_argument(
        "--by-task",
        action="store_true",
        help="one guide per task the demos are labelled with (an .npz demo set's tasks, or "
        "the CSV file-name prefixes: high_3.csv -> high), named after it, instead of "
        "clustering; not with --clusters or a naming flag",
    )
    learn.add_argument(
        "--units",
        choices=UNITS,
        default="m",
        help="unit of the demos' positions, converted to metres before learning (default m)",
    )
    learn.add_argument(
        "--xml-file",
        type=Path,
        default=None,
        help="MJCF scene whose goal_<task> sites name the guides (default: the shipped cupboard)",
    )
    learn.set_defaults(func=learn_command)
    from pvf_gym.cli import guides_add, guides_import

    guides_add.add_parser(guides_sub)
    guides_import.add_parsers(guides_sub)


def _usage_error(message: str) -> NoReturn:
    """A user error of this command (see :func:`pvf_gym.cli.errors.usage_error`)."""
    usage_error("pvf guides learn", message)


def parse_names(text: str) -> list[str]:
    """``--names a,b,c`` as a list; ValueError unless every name is non-empty, distinct and
    free of whitespace (names become dict keys, CLI arguments and figure labels)."""
    names = [n.strip() for n in text.split(",")]
    bad = [n for n in names if not n or any(c.isspace() for c in n)]
    if bad:
        raise ValueError(
            f"--names {text!r}: names must be non-empty, comma-separated and without spaces"
        )
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"--names {text!r}: duplicate name {dupes[0]!r}")
    return names


def scene_goals(xml_path: Path) -> dict[str, FloatArray]:
    """World positions of the ``goal_<task>`` sites of an MJCF scene, keyed by ``<task>``.

    Read from the compiled model's site names, not from a task list, so any scene names its
    own guides. Positions are at ``qpos0`` (goal sites belong to the world, not the arm).
    """
    import mujoco

    if not xml_path.is_file():
        raise FileNotFoundError(f"--xml-file {xml_path} does not exist")
    try:
        model = mujoco.MjModel.from_xml_path(str(xml_path))
    except ValueError as exc:
        message = " ".join(str(exc).split())
        raise ValueError(f"--xml-file {xml_path}: not a loadable MJCF scene ({message})") from None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    goals: dict[str, FloatArray] = {}
    for i in range(model.nsite):
        name = model.site(i).name
        if name.startswith("goal_") and len(name) > len("goal_"):
            goals[name[len("goal_") :]] = data.site_xpos[i].copy()
    return goals


def _example_names(n: int) -> str:
    """Placeholder names for the hint, ``a,b,c`` for up to 26 guides."""
    return ",".join(string.ascii_lowercase[i] if n <= 26 else f"task_{i}" for i in range(n))


def _load(source: Path, units: str) -> DemoSet:
    """Read the demos, convert them to metres and refuse implausible ones (ValueError)."""
    from pvf_gym.guides import load_csv_folder, load_demos
    from pvf_gym.guides.demos import check_plausible, convert_units

    if not source.exists():
        raise FileNotFoundError(
            f"{source} does not exist (give an .npz demo set or a folder of t,x,y,z CSV files)"
        )
    if source.is_dir():
        demos = load_csv_folder(source)
    elif source.suffix.lower() == ".npz":
        demos = load_demos(source)
    else:
        raise ValueError(
            f"{source}: not an .npz demo set; give a .npz file or the folder holding the "
            "t,x,y,z CSV files"
        )
    demos = convert_units(demos, units)
    check_plausible(demos, units)
    if len(demos) < 2:
        raise ValueError(f"{source}: {len(demos)} demo, need >= 2 to learn guides")
    return demos


def learn_command(args: argparse.Namespace) -> int:
    """Load, check, learn, name, save, report and plot; user errors exit with status 2."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from pvf_gym.guides import cluster_purity, learn_library
    from pvf_gym.guides.figure import plot_learning
    from pvf_gym.guides.learn import ClusterNamesError
    from pvf_gym.paths import asset_path

    for flag, value in (("--clusters", args.clusters), ("--components", args.components)):
        if value is not None and value < 1:
            _usage_error(f"{flag} must be >= 1, got {value}")
    if args.out.suffix != ".npz":
        _usage_error(f"--out {args.out}: guide library files must end in .npz")
    chosen = [flag for flag, on in (("--names", args.names is not None),
                                    ("--keep-names", args.keep_names),
                                    ("--names-from-files", args.names_from_files)) if on]  # fmt: skip
    if args.by_task:
        chosen += ["--by-task"] + (["--clusters"] if args.clusters is not None else [])
    if len(chosen) > 1:
        _usage_error(f"give {' or '.join(chosen)}, not both")
    xml = args.xml_file if args.xml_file is not None else asset_path("cupboard.xml")
    try:
        names = parse_names(args.names) if args.names is not None else None
        demos = _load(args.source, args.units)
        goals = scene_goals(xml) if not chosen else {}
    except (ValueError, OSError) as exc:
        _usage_error(str(exc))
    if args.names_from_files and demos.files is None:
        _usage_error(f"--names-from-files: {args.source} is an .npz demo set; names from "
                     "files need a folder of CSV files (or give --names)")  # fmt: skip
    tasks = demo_tasks(demos, args.source) if args.by_task else None
    if args.clusters is not None and args.clusters > len(demos):
        _usage_error(f"--clusters {args.clusters}: {args.source} holds only {len(demos)} demos")

    start = time.perf_counter()
    try:
        library, labels = learn_library(
            demos.trajectories, args.clusters, args.components, seed=args.seed, names=names,
            tasks=tasks,
        )
    except ClusterNamesError as exc:
        _usage_error(f"--names: {exc}; run without --names to list the clusters")
    except ValueError as exc:
        _usage_error(f"{args.source}: {exc}")
    seconds = time.perf_counter() - start
    try:
        library, naming, note = name_guides(args, library, labels.tolist(), demos, goals, xml)
    except ValueError as exc:
        _usage_error(str(exc))
    library.metadata["source"] = str(args.source)
    library.metadata["demo_units"] = args.units
    library.metadata["naming"] = naming
    try:
        path = library.save(args.out)
    except (ValueError, OSError) as exc:
        _usage_error(f"--out {args.out}: {exc}")

    diag = library.metadata["diagnostics"]
    print(
        f"{count(len(demos), 'demo')} from {args.source} → {count(len(library), 'guide')} "
        f"{library.names} in {seconds:.2f} s"
    )
    if demos.tasks is not None:
        print(
            f"cluster purity against the true tasks: {100 * cluster_purity(labels, demos.tasks):.0f} %"
        )
    for c, (name, g) in enumerate(zip(library.names, diag["guides"], strict=True)):
        rmse = g["loo_rmse_mm_chosen"]
        rmse_text = "n/a (single demo)" if rmse is None else f"{rmse:.2f} mm"
        print(
            f"  cluster {c}, guide '{name}': {count(len(g['demos']), 'demo')}, "
            f"K = {g['n_components']}, leave-one-demo-out RMSE {rmse_text}"
        )
        members = ", ".join(_member(demos, j) for j in g["demos"])
        print(f"    {'' if demos.files is not None else 'demos '}{members}")
        print(f"    named by {naming['per_guide'][c]}")
    if note is not None:
        print(note)
    print(
        f"GMR µ, J, Σ for {count(len(library), 'guide')}: {_gmr_microseconds(library):.1f} µs per call"
    )
    figure = args.figure if args.figure is not None else path.with_suffix(".png")
    print(
        f"library: {path}\nfigure: {plot_learning(figure, demos.trajectories, labels.tolist(), library)}"
    )
    return 0


def demo_tasks(demos: DemoSet, source: Path) -> list[str]:
    """The task label of every demo for ``--by-task``: the set's tasks, or the CSV prefixes.

    A user error (exit 2) when neither labels every demo.
    """
    from pvf_gym.guides.learn import file_prefix

    if demos.tasks is not None:
        return list(demos.tasks)
    if demos.files is not None:
        return [file_prefix(f) for f in demos.files]
    _usage_error(f"--by-task: {source} labels no demo with its task (an .npz demo set needs "
                 "its 'tasks' array; CSV files name it by their prefix: high_3.csv -> high)")  # fmt: skip


def name_guides(
    args: argparse.Namespace,
    library: Any,
    labels: list[int],
    demos: DemoSet,
    goals: dict[str, FloatArray],
    xml: Path,
) -> tuple[Any, dict[str, Any], str | None]:
    """Name the guides by the first rule that applies: (library, naming record, note).

    ``--names``, ``--keep-names`` or ``--names-from-files`` if given (the last a ValueError
    when the files do not name the clusters); otherwise the scene's goal sites, then the
    file names, each only when unambiguous, else ``guide_0..`` with a note saying why each
    rule did not apply. The record (``metadata["naming"]``) says in ``per_guide`` which
    rule named each guide.
    """
    from pvf_gym.guides.learn import names_from_files, names_from_goals

    n = len(library)
    if args.by_task:
        return library, {"rule": "--by-task", "per_guide": ["its demos' task label"] * n}, None
    if args.names is not None:
        return library, {"rule": "--names", "per_guide": ["--names"] * n}, None
    if args.keep_names:
        return library, {"rule": "--keep-names", "per_guide": ["--keep-names"] * n}, None
    file_names, file_reason = names_from_files(demos.files, labels)
    if args.names_from_files:
        if file_reason is not None:
            raise ValueError(f"--names-from-files: {file_reason}; give --names in cluster order")
        return (*_by_files(library, file_names, labels, demos, "--names-from-files"), None)
    goal_names, goal_reason = names_from_goals(library, goals)
    if goal_reason is None:
        ends, _, _ = library.evaluate(np.ones(n))
        per = [f"the goal site goal_{g} of {xml.name}, "
               f"{100 * np.linalg.norm(ends[i] - goals[g]):.1f} cm from its end"
               for i, g in enumerate(goal_names)]  # fmt: skip
        record = {"rule": "nearest goal site", "scene": str(xml), "per_guide": per}
        return library.with_names(goal_names), record, None
    if file_reason is None:
        named, record = _by_files(library, file_names, labels, demos, "file-name prefix")
        record["goal_sites_reason"] = goal_reason
        return named, record, None
    record = {"rule": "none (guide_0..)", "scene": str(xml),
              "per_guide": ["no rule (the default name)"] * n,
              "goal_sites_reason": goal_reason, "file_names_reason": file_reason}  # fmt: skip
    note = (f"note: guides named guide_0..guide_{n - 1}: no unambiguous goal in {xml.name} "
            f"({goal_reason}), and not after the file names ({file_reason}); name them in "
            f"cluster order with --names {_example_names(n)}")  # fmt: skip
    return library, record, note


def _by_files(
    library: Any, names: list[str], labels: list[int], demos: DemoSet, rule: str
) -> tuple[Any, dict[str, Any]]:
    """The library named after its clusters' file-name prefixes, and its naming record."""
    files = demos.files or []
    per = []
    for c, name in enumerate(names):
        mine = [files[i].name for i, lab in enumerate(labels) if lab == c]
        shown = ", ".join(mine[:2]) + (", ..." if len(mine) > 2 else "")
        per.append(f"the file-name prefix {name!r} of its {count(len(mine), 'demo')} ({shown})")
    return library.with_names(names), {"rule": rule, "per_guide": per}


def _member(demos: DemoSet, j: int) -> str:
    """A demo in the cluster listing: file name (CSV) or index (NPZ), with its task if known."""
    label = demos.label(j)
    return f"{label} ({demos.tasks[j]})" if demos.tasks is not None else label


def _gmr_microseconds(library: Any, repeats: int = 5000) -> float:
    """Best-of-5 time of one ``evaluate_into`` call for the whole library."""
    n = len(library)
    phases = np.full(n, 0.5)
    means, jac, cov = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3))
    library.evaluate_into(phases, means, jac, cov)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            library.evaluate_into(phases, means, jac, cov)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return 1e6 * best
