"""Fig. 4 by who demonstrated: the shipped 20 people's guides against one person's.

    .venv/bin/python scripts/compare_demonstrators.py [--singles 0,1,2,3,4] [--users 10]
        [--episodes 2] [--workers 2]

The paper's guides were taught by "the user" (Section VI.A), one person, and used by four;
the shipped guides (``agents.demonstrators``) are taught by 20 people of the person model,
two demos each per task. This script asks how much of Fig. 4's agreement depends on that
choice. For each ``j`` of ``--singles``, one person (``make_person(seed=[7001 + j, 0])``)
gives all 40 demos of each task of ``pvf_gym/Cupboard-v0``, the guides are learned from
them as the shipped ones are (``task_guides``), and the same benchmark people predict the 12
cells of Fig. 4 with those guides (``scripts/calibrate_population.py --predict-only
--guides``, run as it is). The first row is the shipped guides. Printed: each cell's
deviation from the paper and how many of the 12 are within ±30 %, with the demonstrator's
route habit (its ``route_bow`` and the offset of its habit, cm).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from agents.demonstrators import (
    DEMONSTRATOR_SEED,
    DEMOS_PER_TASK,
    record_demonstrations,
    task_guides,
)
from agents.person import make_person
from pvf_gym.paths import asset_path

ROOT = Path(__file__).resolve().parents[1]
CELL_ORDER = tuple(
    (shelf, mode, measure)
    for shelf in ("lower", "upper")
    for mode in ("none", "single", "multi")
    for measure in ("time_s", "tracking_error_cm")
)
"""The 12 cells in the order the table prints them (Task 1 = lower, Task 2 = upper)."""


def predictions(guides: Path, out: Path, users: int, episodes: int, workers: int) -> list[dict]:
    """The 12 rows ``calibrate_population.py --predict-only --guides`` writes for ``guides``."""
    command = [sys.executable, str(ROOT / "scripts" / "calibrate_population.py"), "--predict-only",
               "--guides", str(guides), "--users", str(users), "--episodes", str(episodes),
               "--workers", str(workers), "--out", str(out)]  # fmt: skip
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return list(json.loads(out.read_text(encoding="utf-8"))["people"]["predictions"])


def one_person_guides(j: int, folder: Path) -> tuple[Path, str]:
    """Guides from one person's 40 demos per task, and a line describing that person."""
    seed = DEMONSTRATOR_SEED + j
    demos = record_demonstrations(per_task=DEMOS_PER_TASK, per_person=DEMOS_PER_TASK, seed=seed)
    path = task_guides(demos).save(folder / f"one_{j}_guides.npz")
    person = make_person(seed=[seed, 0], change_of_mind=0.0, name="demonstrator0")
    habit_cm = 100.0 * float(np.linalg.norm(person.habit))
    return (
        path,
        f"one person (seed {seed}; bow {100 * person.params.route_bow:.1f} cm, habit {habit_cm:.1f} cm)",
    )


def row(label: str, cells: list[dict]) -> str:
    """One table line: the label, each cell's deviation (a star when beyond ±30 %), the count."""
    by_key = {(c["shelf"], c["mode"], c["measure"]): c for c in cells}
    parts = [
        f"{by_key[k]['relative']:+.0%}{'' if by_key[k]['within_30pct'] else '*'}"
        for k in CELL_ORDER
    ]
    within = sum(c["within_30pct"] for c in cells)
    return f"| {label} | " + " | ".join(parts) + f" | {within} / 12 |"


def offsets(text: str) -> list[int]:
    """``--singles``: comma-separated non-negative integers."""
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected integers such as 0,1,2") from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected non-negative integers such as 0,1,2")
    return values


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--singles", type=offsets, default=[0, 1, 2, 3, 4],
                    help="one-person demonstrators, by offset from seed 7001 (default 0,1,2,3,4)")  # fmt: skip
    ap.add_argument("--users", type=int, default=10)
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if args.users < 1 or args.episodes < 1 or args.workers < 1:
        ap.error("--users, --episodes and --workers must be >= 1")
    header = " | ".join(
        f"{s[0].upper()} {m} {'t' if q == 'time_s' else 'e'}" for s, m, q in CELL_ORDER
    )
    print(f"Fig. 4 on pvf_gym/Cupboard-v0 by who taught the guides: {args.users} people x "
          f"{args.episodes} episodes per shelf and mode; each cell simulated / paper - 1, "
          "* beyond +-30 % (L = lower shelf, Task 1; U = upper, Task 2; t time, e error)\n")  # fmt: skip
    print(f"| guides taught by | {header} | within |")
    print("|---|" + "---|" * (len(CELL_ORDER) + 1))
    with tempfile.TemporaryDirectory(prefix="pvf_demonstrators_") as tmp:
        folder = Path(tmp)
        shipped = predictions(asset_path("cupboard_guides.npz"), folder / "shipped.json",
                              args.users, args.episodes, args.workers)  # fmt: skip
        print(row("20 people, 2 demos each (shipped)", shipped), flush=True)
        for j in args.singles:
            guides, label = one_person_guides(j, folder)
            cells = predictions(guides, folder / f"one_{j}.json", args.users, args.episodes,
                                args.workers)  # fmt: skip
            print(row(label, cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
