"""A shipped scene's demonstrations and guides made by people: people demonstrate, the learner learns.

    .venv/bin/python scripts/make_scene_guides.py [SCENE ...] [--per-task N] [--out-dir runs/scene_guides]

One world, as in the paper (Section VI.A): the demonstrations of every scene named here are
given by people of the benchmark's own model (``agents.demonstrators.record_demonstrations``:
people of ``agents.person`` with their own seed, several of them, in "none"), and the
guides are learned from them by the project's learner (``pvf guides learn``: DTW
alignment, GMM/EM, GMR). A scene's demos and guides are written as
``<out-dir>/<prefix>_demos.npz`` and ``<prefix>_guides.npz``, named as the files its env id
reads in ``assets/``; use one with ``--env-kwarg guides=<out-dir>/<prefix>_guides.npz``.
The shipped files are made by this script (``--out-dir assets``); after a change to the
people or the demonstrators, rerun it and regenerate the results that depend on them
(``scripts/results.py``).

Scenes: ``cupboard`` (``pvf_gym/Cupboard-v0``), ``three_shelves`` (``CupboardThree-v0``),
``arm6_cupboard`` (``CupboardArm6-v0``), ``fork`` (``Fork-v0``); all four by default. Each
task's demos are one guide (``--by-task``): the demonstrators say which task they show, and
the fork's three routes share most of their way, so clustering them would group the demos by
demonstrator rather than by goal.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from agents.demonstrators import (  # noqa: E402
    DEMONSTRATOR_SEED,
    DEMOS_PER_TASK,
    record_demonstrations,
)
from pvf_gym.cli import main as pvf  # noqa: E402
from pvf_gym.guides import DemoSet, GuideLibrary, save_demos  # noqa: E402
from pvf_gym.scene import CupboardScene  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENES: dict[str, str] = {
    "cupboard": "cupboard.xml",
    "three_shelves": "cupboard_three_shelves.xml",
    "arm6_cupboard": "arm6_cupboard.xml",
    "fork": "fork_cupboard.xml",
}
"""File prefix of a scene's demos and guides → its MJCF in ``assets/``."""
FIGURES = ROOT / "runs" / "scene_guides"
"""Where each scene's figure of its demos and guides goes, whatever ``--out-dir`` (the
package's ``assets/`` holds data, not pictures)."""


def rebuild(prefix: str, per_task: int, out_dir: Path) -> None:
    """Record ``per_task`` people demos per task of one scene, then learn its guides."""
    xml = ROOT / "assets" / SCENES[prefix]
    demos = record_demonstrations(per_task=per_task, seed=DEMONSTRATOR_SEED, xml_file=xml)
    demo_file = save_demos(out_dir / f"{prefix}_demos.npz", demos.trajectories, demos.dt,
                           tasks=demos.tasks, meta=demos.meta)  # fmt: skip
    print(f"{prefix}: {len(demos)} demos by {len(set(demos.meta['demonstrators']))} people "
          f"-> {demo_file}")  # fmt: skip
    FIGURES.mkdir(parents=True, exist_ok=True)
    figure = FIGURES / f"{prefix}_guides.png"
    status = pvf(["guides", "learn", str(demo_file), "--by-task", "--figure", str(figure),
                  "--xml-file", str(xml), "--out", str(out_dir / f"{prefix}_guides.npz")])  # fmt: skip
    if status:
        raise SystemExit(f"{prefix}: pvf guides learn exited with {status}")
    report_ends(out_dir / f"{prefix}_guides.npz", demos, xml)


def report_ends(library_file: Path, demos: DemoSet, xml: Path) -> None:
    """Per guide: how far its end lies from its goal, and how far its demos went past it.

    "Past" is the deepest any sample goes beyond the goal along the demo's way in, the unit
    vector from its start to the goal: a person who overshoots the goal and comes back.
    """
    library = GuideLibrary.load(library_file)
    scene = CupboardScene(xml)
    ends, _, _ = library.evaluate(np.ones(len(library)))
    for name, end in zip(library.names, ends, strict=True):
        goal = scene.goal_position(name)
        past = []
        for task, x in zip(demos.tasks or [], demos.trajectories, strict=True):
            if task == name:
                way_in = (goal - x[0]) / np.linalg.norm(goal - x[0])
                past.append(max(float(np.max((x - goal) @ way_in)), 0.0))
        print(f"  guide {name!r}: its end is {100 * np.linalg.norm(end - goal):.1f} cm from "
              f"the goal, {100 * float((end - goal) @ way_in):+.1f} cm along the way in; its "
              f"demos went up to {100 * max(past):.1f} cm past the goal (median "
              f"{100 * np.median(past):.1f})")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Rebuild the scenes named (all of :data:`SCENES` by default)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenes", nargs="*", metavar="SCENE",
                    help=f"any of {', '.join(SCENES)} (default: all)")  # fmt: skip
    ap.add_argument("--per-task", type=int, default=DEMOS_PER_TASK,
                    help=f"demos per task (default {DEMOS_PER_TASK}: 20 people × 2)")  # fmt: skip
    ap.add_argument("--out-dir", type=Path, default=ROOT / "runs" / "scene_guides",
                    help="where the demos and guides go (default: runs/scene_guides)")  # fmt: skip
    args = ap.parse_args(argv)
    unknown = [s for s in args.scenes if s not in SCENES]
    if unknown:
        ap.error(f"unknown scene(s) {', '.join(unknown)}; valid: {', '.join(SCENES)}")
    if args.per_task < 2:
        ap.error(f"--per-task {args.per_task}: a guide needs at least 2 demos")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    for prefix in args.scenes or SCENES:
        rebuild(prefix, args.per_task, args.out_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
