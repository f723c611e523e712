"""The shipped trained operators' training records: command, budget, wall time and curve.

    python scripts/training_records.py [NAME ...]      # default: every shipped operator in a body

Reads each ``assets/operators/<name>/model.json`` (written by ``pvf train``) and prints, as
Markdown, the exact command, the timesteps reached and the wall time of the learning (and
of the final evaluation), and the learning curve: success per mode, pooled over the
scenes, at each evaluation point (``--curve-episodes`` episodes per task, mode and scene).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import agents
from agents.trained import META_FILE, operators_root


def record(name: str) -> str:
    root = operators_root()
    assert root is not None
    meta = json.loads((root / name / META_FILE).read_text(encoding="utf-8"))
    config = meta["config"]
    modes = config["modes"]
    lines = [
        f"#### `{name}`",
        "",
        f"`{meta['command']}`",
        "",
        f"* budget: {config['timesteps']:,} timesteps or {config.get('wall_limit_s', 0):g} s of wall "
        f"time, whichever comes first; reached {meta['timesteps']:,} timesteps",
        f"* wall time: {meta['train_wall_time_s'] / 60:.1f} min of training (set-up and curve "
        f"points included), {meta['final_eval_wall_time_s'] / 60:.1f} min of final evaluation",
        f"* scenes: {', '.join(f'`{s}`' for s in meta['scenes'])}; modes trained: {', '.join(modes)}",
        "",
        "| timesteps | " + " | ".join(f"success {m}" for m in modes) + " |",
        "|---|" + "---|" * len(modes),
    ]
    for point in meta.get("learning_curve") or []:
        cells = [f"{100 * point['success'][m]:.0f} %" for m in modes]
        lines.append(f"| {point['timesteps']:,} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*")
    args = parser.parse_args(argv)
    names = args.names or [n for n in ("ppo", "sac", "ppo_naive", "sac_naive")
                           if n in agents.available()]  # fmt: skip
    for name in names:
        print(record(name))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
