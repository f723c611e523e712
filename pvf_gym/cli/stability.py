"""``pvf stability``: free-motion trials checking the Lyapunov analysis of Section V."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pvf_gym import assist


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be an integer >= 1")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{value} must be > 0")
    return value


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from err
    if not values or any(not v > 0.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected positive damping values b")
    return values


def _method_param(text: str) -> tuple[str, float | str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, e.g. margin=0.1")
    try:
        return key.strip(), float(value)
    except ValueError:
        return key.strip(), value.strip()


def add_parser(sub: Any) -> None:
    """Register the ``stability`` subcommand."""
    p = sub.add_parser(
        "stability",
        help="Lyapunov, condition (20) and basin-of-attraction trials (Section V)",
        description="Free-motion trials in 'multi' mode with zero operator force at the "
        "500 Hz control rate; writes stability.json, basin.png and lyapunov.png, and "
        "sweeps.png when --kb-sweep or --frozen-sweep asks for a sweep.",
    )
    p.add_argument("--trials", type=_positive_int, default=200, help="number of trials")
    p.add_argument("--seed", type=int, default=0, help="seed of the start states")
    p.add_argument("--seconds", type=_positive_float, default=3.0, help="simulated s per trial")
    p.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                   help=f"worker processes (default: one per CPU, {os.cpu_count() or 1} here)")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("runs/stability"), help="output folder")
    p.add_argument("--k", type=_positive_float, default=700.0, help="guide stiffness N/m")
    p.add_argument("--b", type=_positive_float, default=50.0, help="guide damping N s/m")
    p.add_argument("--guides", default=None, help="env guides kwarg (default: shipped)")
    p.add_argument("--qvel", type=float, default=0.1,
                   help="initial joint speeds, drawn in ±QVEL rad/s; at most the arm's lowest "
                   "joint speed limit")  # fmt: skip
    p.add_argument("--traces", type=int, default=6, help="trials whose V(t) is plotted")
    p.add_argument("--kb-sweep", type=_floats, default=None, metavar="B1,B2,...",
                   help="damping values b for a k/b sweep (k fixed), e.g. 200,100,50,20,10,5,2; "
                   "writes sweeps.png")  # fmt: skip
    p.add_argument("--frozen-sweep", action="store_true",
                   help="also compare frozen (Section V.A) with moving (V.C) mechanisms; "
                   "writes sweeps.png")  # fmt: skip
    p.add_argument("--sweep-trials", type=_positive_int, default=40, help="trials per sweep point")
    p.add_argument("--storage", choices=("paper", "full"), default="full",
                   help="storage the top-level summary reports: 'paper' = V of eq. (12), "
                   "'full' = H = V + orientation and posture potentials; each plus the tank's T")  # fmt: skip
    p.add_argument("--frozen", action="store_true",
                   help="fixed virtual mechanisms (Section V.A, env frozen_phases=True)")  # fmt: skip
    p.add_argument("--energy-tank", action="store_true",
                   help="env energy_tank=True: weight changes are paid from an energy tank")  # fmt: skip
    p.add_argument("--method", "--assistance-method", dest="method",
                   default=assist.DEFAULT_METHOD,
                   help="env assistance_method: how 'multi' weights the guides, a registered "
                   f"name ({', '.join(assist.available())}) or MODULE:FACTORY "
                   f"(default: {assist.DEFAULT_METHOD})")  # fmt: skip
    p.add_argument("--method-param", "--assistance-param", dest="method_params",
                   type=_method_param, action="append", default=[], metavar="KEY=VALUE",
                   help="one entry of env assistance_params (repeatable), e.g. margin=0.1")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the trials and sweeps, print the summary and the files written."""
    from tqdm import tqdm

    from pvf_gym.assist import resolve
    from pvf_gym.cli.errors import usage_error
    from pvf_gym.scene import CupboardScene
    from pvf_gym.scene.limits import joint_speed_limits
    from pvf_gym.stability import StabilityRun, run_stability
    from pvf_gym.stability.text import summary_lines

    limits = joint_speed_limits(CupboardScene())
    highest = float("inf") if limits is None else float(limits.min())
    if not 0.0 <= args.qvel <= highest:
        print(f"pvf stability: --qvel {args.qvel:g}: must be between 0 and {highest:.3g} rad/s, "
              "the arm's lowest joint speed limit", file=sys.stderr)  # fmt: skip
        return 2

    method_params = dict(args.method_params) or None
    try:
        resolve(args.method, method_params)
    except ValueError as err:
        usage_error("pvf stability", str(err))

    def progress(it: Iterable[Any], total: int, label: str) -> Iterable[Any]:
        return tqdm(it, total=total, desc=label, unit="trial")

    cfg = StabilityRun(
        trials=args.trials, seed=args.seed, seconds=args.seconds, workers=args.workers,
        k=args.k, b=args.b, guides=args.guides, qvel_scale=args.qvel, n_traces=args.traces,
        kb_sweep=tuple(args.kb_sweep or ()), frozen_sweep=args.frozen_sweep,
        sweep_trials=args.sweep_trials, frozen=args.frozen, energy_tank=args.energy_tank,
        storage=args.storage, assistance_method=args.method, assistance_params=method_params,
    )  # fmt: skip
    t0 = time.perf_counter()
    res = run_stability(cfg, args.out, progress)
    wall = time.perf_counter() - t0
    lines = summary_lines(res, args.seconds, args.workers, wall, args.frozen, args.energy_tank)
    print("\n".join(lines))
    figures = ["basin.png", "lyapunov.png"] + (["sweeps.png"] if res["sweeps"] else [])
    print(f"files in {args.out}: stability.json, {', '.join(figures)}")
    return 0
