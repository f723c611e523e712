"""Learning curves of trained operators from their TensorBoard logs (README picture).

    .venv/bin/python scripts/plot_training.py runs/ppo_multi runs/sac_multi [--out docs/img/training.png]
    .venv/bin/python scripts/plot_training.py --modes runs/ppo runs/sac [--out docs/img/training_modes.png]

Each argument is a ``pvf train --out`` folder. Plots the training episodes' return,
success rate and length (``rollout/*``, a running mean over recent episodes) and the
periodic evaluation's success rate (``eval/success_rate``, absent from ``--modes`` runs)
against timesteps; the training episodes are the stochastic policy's, with its exploration
noise.

With ``--modes`` (runs trained with ``pvf train --modes``), plots the learning curve per
assistance mode instead: the success rate of the limited operator on the curve's fixed
seeded episodes at each evaluation point (``eval/modes.json``), one panel per mode.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib.pyplot as plt
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

PANELS = (
    ("rollout/ep_rew_mean", "training return"),
    ("rollout/success_rate", "training success rate"),
    ("eval/success_rate", "evaluation success rate"),
    ("rollout/ep_len_mean", "episode length [steps of 20 ms]"),
)


def scalars(run: Path, tag: str) -> tuple[list[int], list[float]]:
    """(steps, values) of ``tag`` over every event file of the run."""
    steps: list[int] = []
    values: list[float] = []
    for events in sorted((run / "tb").glob("*")):
        acc = EventAccumulator(str(events))
        acc.Reload()
        if tag in acc.Tags()["scalars"]:
            for e in acc.Scalars(tag):
                steps.append(e.step)
                values.append(e.value)
    return steps, values


def plot_modes(runs: list[Path], out: Path) -> None:
    """One panel per mode: evaluation success against timesteps, a line per run."""
    curves = {}
    for run in runs:
        path = run / "eval" / "modes.json"
        if not path.is_file():
            raise SystemExit(f"{path} not found: give the --out folder of a pvf train --modes run")
        curves[run.name] = json.loads(path.read_text())
    drawn = next(iter(curves.values()))[0]["success"]
    modes = [m for m in ("none", "single", "multi") if m in drawn]
    fig, axes = plt.subplots(1, len(modes), figsize=(4.2 * len(modes), 3.4), sharey=True)
    for ax, mode in zip(axes, modes, strict=True):
        for name, curve in curves.items():
            steps = [p["timesteps"] for p in curve]
            ax.plot(steps, [p["success"][mode] for p in curve], marker=".", label=name)
        ax.axhline(0.9, color="grey", lw=0.8, ls="--")
        ax.set_title(f"'{mode}' mode: evaluation success", fontsize=10)
        ax.set_xlabel("timesteps")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("One operator trained across modes under a person's limits (pvf train --modes)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="pvf train output folders")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--modes", action="store_true", help="per-mode learning curves")
    args = parser.parse_args()
    if args.modes:
        plot_modes(args.runs, args.out or Path("docs/img/training_modes.png"))
        return
    args.out = args.out or Path("docs/img/training.png")
    for run in args.runs:
        if not (run / "tb").is_dir():
            raise SystemExit(f"{run} has no tb/ folder: give the --out folder of a pvf train run")
    data = {run: {tag: scalars(run, tag) for tag, _ in PANELS} for run in args.runs}
    # A --modes run logs no eval/success_rate (its curve is per mode): drop empty panels.
    panels = [(t, label) for t, label in PANELS if any(d[t][0] for d in data.values())]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.8 * len(panels), 3.4), squeeze=False)
    for run in args.runs:
        for ax, (tag, label) in zip(axes[0], panels, strict=True):
            steps, values = data[run][tag]
            ax.plot(steps, values, marker="." if tag.startswith("eval") else None, label=run.name)
            ax.set_title(label, fontsize=10)
            ax.set_xlabel("timesteps")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle("Training episodes of pvf train runs (commands in each run's model.json)")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(args.out)


if __name__ == "__main__":
    main()
