"""The learned arbitration's training curve: success, error and effort per rollout.

    python scripts/learned_curve.py                       # the shipped record
    python scripts/learned_curve.py --record runs/train-method/record.json --out runs/curve

Reads the ``record.json`` that ``pvf train-method`` writes beside its model (the shipped one
is ``assets/methods/learned/record.json``), draws ``curve.png`` in ``--out`` (each rollout's
finished episodes, and their running mean over ``--window`` rollouts) and prints a table
of that running mean at ten points of the run. The training episodes are the training
people's on the training scenes, with changes of mind drawn, so their success is not the
benchmark's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.paths import asset_path

MEASURES = (("success", "success", 100.0, "%"), ("error_cm", "tracking error", 1.0, "cm"),
            ("effort_Ns", "effort", 1.0, "N·s"))  # fmt: skip


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each point (fewer at the start)."""
    sums = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (sums[idx] - sums[lo]) / (idx - lo)


def load(path: Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
        record["curve"]
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"learned_curve.py: {path}: not a pvf train-method record ({exc})") from None
    return record


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--record", type=Path, default=None, help="record.json (default: the shipped one)")
    parser.add_argument("--out", type=Path, default=Path("runs/learned_curve"), help="folder for curve.png")
    parser.add_argument("--window", type=int, default=10, help="rollouts in the running mean")
    args = parser.parse_args(argv)
    path = args.record or asset_path("methods/learned/record.json")
    record = load(path)
    points = [p for p in record["curve"] if p.get("episodes")]
    if not points:
        raise SystemExit(f"learned_curve.py: {path}: no rollout finished an episode")
    steps = np.array([p["timesteps"] for p in points], dtype=float)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
    smooth = {}
    for ax, (key, label, scale, unit) in zip(axes, MEASURES, strict=True):
        y = scale * np.array([p[key] for p in points])
        smooth[key] = running_mean(y, args.window)
        ax.plot(steps / 1e6, y, ".", color="0.75", ms=3, label="one rollout")
        ax.plot(steps / 1e6, smooth[key], color="C0", label=f"mean of {args.window}")
        ax.set_xlabel("operator steps (millions)")
        ax.set_ylabel(f"{label} [{unit}]")
    axes[0].legend(loc="lower right")
    fig.suptitle(f"pvf train-method: {record.get('timesteps_done', int(steps[-1]))} steps in "
                 f"{record.get('wall_s', points[-1]['wall_s'])} s ({record.get('stopped', '?')})")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "curve.png", dpi=110)
    plt.close(fig)

    print(f"`{' '.join(record.get('command', []))}`: {record.get('timesteps_done')} steps in "
          f"{record.get('wall_s')} s, stopped by {record.get('stopped')}; running mean of "
          f"{args.window} rollouts (training people and scenes)\n")  # fmt: skip
    print("| steps | wall [s] | success [%] | error [cm] | effort [N·s] |")
    print("|---|---|---|---|---|")
    for i in np.unique(np.linspace(0, len(points) - 1, 10).round().astype(int)):
        print(f"| {int(steps[i])} | {points[i]['wall_s']:.0f} | {smooth['success'][i]:.1f} | "
              f"{smooth['error_cm'][i]:.2f} | {smooth['effort_Ns'][i]:.1f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
