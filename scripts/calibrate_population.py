"""Fit a population's ranges to the paper's unassisted results, and nothing else.

    .venv/bin/python scripts/calibrate_population.py [--kind people|scripted] [--predict-only [--population F]] [--guides FILE] [--budget N]
        [--episodes E] [--users U] [--workers W] [--out assets/population.json]

``--kind people`` (the default): the people of ``agents.person``, the benchmark's default
population. Their arm stiffness K_h, reliance r, delay and force limit are drawn from
their literature ranges (``agents.person.RANGES``) and not fitted. Fitted are three
centres, each the middle of a uniform range of fixed relative width: the hand ``speed``
(±25 %), the via points' ``route_scatter`` (±50 %) and the route's ``route_bow``
(±50 %), searched in log space by Nelder-Mead with common random numbers (the same
people, seeds ``[12345, i]``, and episode seeds at every evaluation). It prints target
vs fitted with the residuals, then the **predictions**: the same people, same seeds, in
"single" and "multi", against the paper's assisted columns (never fitted), each cell
marked when it misses ±30 %. **One world:** unless ``--guides`` names a library, every
evaluation re-teaches the cupboard's guides with demonstrators drawn from the candidate
ranges (``agents.demonstrators``, seeds fixed), as the shipped guides are taught by people
of the shipped ranges; the unassisted error is then measured against the guides that
population would give. It writes the ``"people"`` section of ``--out`` (ranges,
calibration, predictions), keeping the rest of the file. ``--predict-only`` recomputes
only the predictions of the ranges already in ``--out`` (after a change to how people use
the guides, which does not act without guides and so leaves the fit as it was).

``--kind scripted``: the older scripted styles of ``agents.human``, as below; it writes
the file's other sections and keeps the ``"people"`` one.

Targets: the "gravity compensation only" column of the paper's Fig. 4 (Raiola et al.,
ISIC 2015): tracking error 3.0 / 5.2 cm and execution time 2.7 / 3.3 s for its tasks
1 / 2. The assisted columns ("single", "multi") are never read here: they stay
predictions, compared with the paper in the README.

Task mapping (the paper does not say which task is which shelf): **Task 1 → lower,
Task 2 → upper.** Before any fitting, our unassisted users took longer and strayed
farther on the upper shelf than on the lower one (the upper compartment sits behind the
side wall's edge, which the route has to clear), and the paper's Task 2 is the slower,
less accurate one in both measures; the mapping keeps that ordering.

What is fitted: four scale factors of the built-in ranges (``agents.human``), searched in
log space by Nelder-Mead (scipy) with common random numbers (the same users and episode
seeds at every evaluation, so the objective is deterministic):

* ``speed``: multiplies the range of the hand speed;
* ``precision``: multiplies the range of the via-point scatter;
* ``detour``: multiplies every range of how far a route bows away from the cupboard and
  of how high it lifts the object (a person's own route, not the teacher's);
* ``careless``: multiplies the share of careless straight reaches (the other styles
  share the rest in their built-in proportions).

The objective is the sum of squared relative residuals of the four numbers. It prints
target vs fitted and the residuals, and writes the ranges with their provenance
atomically to ``--out`` (by default the file ``agents.make_population`` reads).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import shlex
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from multiprocessing import get_context
from pathlib import Path
from typing import Any

os.environ["OMP_NUM_THREADS"] = "1"
os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"
os.environ["NUMBA_NUM_THREADS"] = "1"

import json

import gymnasium as gym
import numpy as np
from scipy.optimize import minimize

import pvf_gym
from agents.demonstrators import DEMOS_PER_TASK, record_demonstrations, task_guides
from agents.human import (
    STYLES,
    PopulationSpec,
    builtin_spec,
    draw_population,
    save_population_spec,
)
from agents.person import DRAW_RANGES, RANGES, check_ranges, person_of_seed
from pvf_gym.benchmark import run_episode
from pvf_gym.benchmark.measures import episode_measures
from pvf_gym.benchmark.report import FIG4_TOLERANCE, PAPER_FIG4, relative_to_paper
from pvf_gym.files import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]
TASK_OF_SHELF = {"lower": "Task 1", "upper": "Task 2"}
"""The paper's task for each of our shelves (see the module docstring for why)."""
TARGETS = {
    ("lower", "time_s"): 2.7,
    ("upper", "time_s"): 3.3,
    ("lower", "tracking_error_cm"): 3.0,
    ("upper", "tracking_error_cm"): 5.2,
}
"""Fig. 4, unassisted column only: (shelf, measure) → the paper's value."""
SCALES = ("speed", "precision", "detour", "careless")
"""The fitted scale factors, in the search vector's order."""
SCALE_BOUNDS = {
    "speed": (0.5, 2.0),
    "precision": (0.25, 4.0),
    "detour": (0.25, 4.0),
    "careless": (0.0, 3.0),
}
"""Each scale is clipped to its interval: outside it the population stops being human
(a mean hand speed beyond 0.8 m/s while steering a robot arm, via-points scattered by more
than the compartment's size)."""
POPULATION_SEED = 12345
"""Seed of the calibration's own users (not the benchmark's, which use seed 0)."""

_ENV: dict[str, Any] = {}


def scaled_spec(scales: dict[str, float], base: PopulationSpec | None = None) -> PopulationSpec:
    """The built-in ranges with the four scale factors applied (see the module docstring)."""
    base = builtin_spec() if base is None else base
    ranges = dict(base.ranges)
    style_ranges = {s: dict(r) for s, r in base.style_ranges.items()}

    def scale(r: tuple[float, float], f: float) -> tuple[float, float]:
        return (r[0] * f, r[1] * f)

    ranges["speed"] = scale(ranges["speed"], scales["speed"])
    ranges["precision"] = scale(ranges["precision"], scales["precision"])
    ranges["detour"] = scale(ranges["detour"], scales["detour"])
    ranges["lift"] = scale(ranges["lift"], scales["detour"])
    for overrides in style_ranges.values():
        if "detour" in overrides:
            overrides["detour"] = scale(overrides["detour"], scales["detour"])
    probs = dict(base.style_probabilities)
    straight = min(probs.get("straight", 0.0) * scales["careless"], 0.9)
    rest = 1.0 - probs.get("straight", 0.0)
    probs = {
        s: (straight if s == "straight" else p * (1.0 - straight) / rest) for s, p in probs.items()
    }
    return PopulationSpec(ranges=ranges, style_probabilities=probs, style_ranges=style_ranges)


def _init_worker() -> None:
    from pvf_gym.benchmark.runner import pin_threads

    pin_threads()
    _ENV["env"] = gym.make(pvf_gym.ENV_ID, assistance="none")


def _user_episodes(job: tuple[dict[str, Any], str, int, int, int]) -> list[tuple[float, ...]]:
    """(shelf index, time, error) of every episode of one calibration user, unassisted."""
    spec_json, style, n_users, index, episodes = job
    if "env" not in _ENV:
        _init_worker()
    spec = PopulationSpec(
        ranges={k: tuple(v) for k, v in spec_json["ranges"].items()},
        style_probabilities={style: 1.0},
        style_ranges={
            s: {k: tuple(v) for k, v in r.items()} for s, r in spec_json["style_ranges"].items()
        },
    )
    seed = POPULATION_SEED + STYLES.index(style)
    user = draw_population(n_users, seed, spec)[index]
    out = []
    for i, shelf in enumerate(TASK_OF_SHELF):
        for e in range(episodes):
            log = run_episode(_ENV["env"], user, seed=1000 * index + e, task=shelf)
            m = episode_measures(log, "none")
            out.append((float(i), float(m["time_s"]), float(m["tracking_error_cm"])))
    return out


class _Fit:
    """What both fits share: the worker pool, the loss against the paper and the log."""

    initializer: Callable[[], None] | None = None
    """Run in each worker process when it starts (the scripted fit pins its threads there)."""

    def __init__(
        self,
        users: int,
        episodes: int,
        workers: int,
        guides: str | None = None,
        demos_per_task: int = DEMOS_PER_TASK,
    ) -> None:
        self.users, self.episodes, self.guides = users, episodes, guides
        self.demos_per_task = demos_per_task
        self.pool: Any = (
            get_context("spawn").Pool(workers, type(self).initializer) if workers > 1 else None
        )
        self.history: list[tuple[dict[str, float], dict[tuple[str, str], float], float]] = []

    def log(
        self, params: dict[str, float], fitted: dict[tuple[str, str], float], digits: int
    ) -> float:
        """The relative squared error of ``fitted`` against ``TARGETS``, logged and printed."""
        loss = float(sum(((fitted[k] - v) / v) ** 2 for k, v in TARGETS.items()))
        self.history.append((params, fitted, loss))
        shown = " ".join(f"{k}={v:.{digits}f}" for k, v in params.items())
        print(f"  eval {len(self.history):3d}: {shown}  loss={loss:.4f}", flush=True)
        return loss

    def close(self) -> None:
        """Stop the worker processes."""
        if self.pool is not None:
            self.pool.close()
            self.pool.join()


class Evaluator(_Fit):
    """The unassisted means of a candidate population, with a log of every evaluation.

    Stratified by style: ``users`` people of each style, and the population's mean is the
    style means weighted by the style shares. Sampling the styles instead would make the
    objective jump whenever a share crossed one user's draw, and leave rare styles out.
    """

    initializer = staticmethod(_init_worker)

    def means(self, spec: PopulationSpec) -> dict[tuple[str, str], float]:
        """Mean time and error per shelf, over users and episodes, weighted by style share."""
        styles = [s for s in STYLES if spec.style_probabilities.get(s, 0.0) > 0.0]
        jobs = [
            (spec.to_json(), s, self.users, i, self.episodes)
            for s in styles
            for i in range(self.users)
        ]
        runs = self.pool.map(_user_episodes, jobs) if self.pool else map(_user_episodes, jobs)
        per_style: dict[str, list[tuple[float, ...]]] = {s: [] for s in styles}
        for (_, style, *_rest), rows in zip(jobs, runs, strict=True):
            per_style[style].extend(rows)
        result = {}
        for i, shelf in enumerate(TASK_OF_SHELF):
            for col, measure in ((1, "time_s"), (2, "tracking_error_cm")):
                result[(shelf, measure)] = float(
                    sum(
                        spec.style_probabilities[s]
                        * np.mean([r[col] for r in per_style[s] if r[0] == i])
                        for s in styles
                    )
                )
        return result

    def __call__(self, log_scales: Sequence[float]) -> float:
        scales = {
            k: float(np.clip(np.exp(x), *SCALE_BOUNDS[k]))
            for k, x in zip(SCALES, log_scales, strict=True)
        }
        return self.log(scales, self.means(scaled_spec(scales)), 3)


def fit_table(fitted: dict[tuple[str, str], float]) -> str:
    """Target vs fitted, with the residual, one line per number."""
    lines = [
        f"{'paper task':<8} {'our shelf':<9} {'measure':<18} {'target':>7} {'fitted':>7} {'resid':>7}"
    ]
    for (shelf, measure), target in TARGETS.items():
        got = fitted[(shelf, measure)]
        lines.append(
            f"{TASK_OF_SHELF[shelf]:<10} {shelf:<9} {measure:<18} {target:7.2f} {got:7.2f} "
            f"{got - target:+7.2f}"
        )
    return "\n".join(lines)


# ------------------------------------------------------------------------------ people
PEOPLE_FITTED = {"speed": 0.25, "route_scatter": 0.5, "route_bow": 0.5}
"""The fitted people's parameters and the half-width of their range, relative to its centre."""
PEOPLE_START = {"speed": 0.25, "route_scatter": 0.0125, "route_bow": 0.03}
"""Where the search starts: the centres of ``agents.person.DRAW_RANGES``."""
MODES = ("none", "single", "multi")
TOLERANCE = FIG4_TOLERANCE
"""A cell is within the goal when |fitted − paper| <= 30 % of the paper's value."""


def people_ranges(centres: dict[str, float]) -> dict[str, tuple[float, float]]:
    """The draw ranges with the fitted centres, each clipped to its valid range.

    The centre itself is first clipped into the valid range (the search may step outside
    it), so the range is never empty.
    """
    ranges = dict(DRAW_RANGES)
    for name, half in PEOPLE_FITTED.items():
        lo, hi = RANGES[name]
        c = min(max(centres[name], lo), hi)
        ranges[name] = (max(lo, c * (1.0 - half)), min(hi, c * (1.0 + half)))
    return ranges


def _person_episodes(
    job: tuple[dict[str, list[float]], int, int, tuple[str, ...]],
) -> list[tuple[Any, ...]]:
    """(shelf index, mode, time, error) of every episode of one calibration person."""
    ranges_json, index, episodes, modes, guides = job
    from pvf_gym.benchmark.operator import bind_operator
    from pvf_gym.benchmark.runner import pin_threads

    pin_threads()
    if _ENV.get("people_guides") != guides:  # a world re-taught: its envs, not the last one's
        for env in _ENV.get("people", {}).values():
            env.close()
        _ENV["people"], _ENV["people_guides"] = {}, guides
    envs = _ENV["people"]
    ranges = {k: (float(v[0]), float(v[1])) for k, v in ranges_json.items()}
    person = person_of_seed(np.random.SeedSequence([POPULATION_SEED, index]), ranges, f"cal{index}")
    out = []
    for mode in modes:
        if mode not in envs:
            envs[mode] = gym.make(pvf_gym.ENV_ID, assistance=mode,
                                  **({} if guides is None else {"guides": guides}))  # fmt: skip
        bind_operator(person, envs[mode])
        for i, shelf in enumerate(TASK_OF_SHELF):
            for e in range(episodes):
                log = run_episode(envs[mode], person, seed=1000 * index + e, task=shelf)
                m = episode_measures(log, mode)
                out.append((i, mode, float(m["time_s"]), float(m["tracking_error_cm"])))
    return out


class PeopleEvaluator(_Fit):
    """Mean time and error per shelf and mode of ``users`` people, with every evaluation logged."""

    worlds: Path | None = None
    """The folder of the re-taught worlds, made at the first one."""

    def world(self, ranges: dict[str, tuple[float, float]]) -> str:
        """The guide library the evaluation uses: ``--guides``, else one taught by ``ranges``.

        One world, as in the paper: the shipped guides are learned from demonstrators drawn
        from the users' own ranges (``agents.demonstrators``), so a candidate population
        re-teaches them (the same demonstrator seeds at every evaluation, so the objective
        stays deterministic) and is measured against the guides its own people would give.
        """
        if self.guides is not None:
            return self.guides
        library = task_guides(record_demonstrations(self.demos_per_task, ranges=ranges))
        if self.worlds is None:
            self.worlds = Path(tempfile.mkdtemp(prefix="pvf_calibration_"))
        return str(library.save(self.worlds / f"world_{len(self.history)}.npz"))

    def close(self) -> None:
        """Stop the worker processes and delete the re-taught worlds."""
        super().close()
        if self.worlds is not None:
            shutil.rmtree(self.worlds, ignore_errors=True)

    def means(
        self, ranges: dict[str, tuple[float, float]], modes: tuple[str, ...] = ("none",)
    ) -> dict[tuple[str, str, str], float]:
        """(shelf, mode, measure) → the mean over people and episodes."""
        guides = self.world(ranges)
        jobs = [({k: list(v) for k, v in ranges.items()}, i, self.episodes, modes, guides)
                for i in range(self.users)]  # fmt: skip
        runs = self.pool.map(_person_episodes, jobs) if self.pool else map(_person_episodes, jobs)
        rows = [r for run in runs for r in run]
        result = {}
        for i, shelf in enumerate(TASK_OF_SHELF):
            for mode in modes:
                sel = [r for r in rows if r[0] == i and r[1] == mode]
                result[(shelf, mode, "time_s")] = float(np.mean([r[2] for r in sel]))
                result[(shelf, mode, "tracking_error_cm")] = float(np.mean([r[3] for r in sel]))
        return result

    def __call__(self, log_centres: Sequence[float]) -> float:
        centres = {k: float(np.exp(x)) for k, x in zip(PEOPLE_FITTED, log_centres, strict=True)}
        ranges = people_ranges(centres)
        got = self.means(ranges)
        fitted = {(s, m): got[(s, "none", m)] for (s, m) in TARGETS}
        return self.log(centres, fitted, 4)


def paper_value(shelf: str, mode: str, measure: str) -> float:
    """The paper's Fig. 4 mean for our ``shelf`` (through :data:`TASK_OF_SHELF`) and ``mode``."""
    return PAPER_FIG4[measure][TASK_OF_SHELF[shelf]][MODES.index(mode)]


def prediction_table(means: dict[tuple[str, str, str], float]) -> tuple[str, list[dict[str, Any]]]:
    """Every cell of Fig. 4 against the simulation: the text table and its rows.

    "none" is the fitted column; "single" and "multi" are predictions. A cell misses when
    it is more than :data:`TOLERANCE` off the paper's value.
    """
    lines = [f"{'paper task':<10} {'shelf':<6} {'mode':<7} {'measure':<18} {'paper':>6} "
             f"{'sim':>6} {'rel':>7}  within 30 %"]  # fmt: skip
    rows = []
    for shelf in TASK_OF_SHELF:
        for mode in MODES:
            for measure in ("time_s", "tracking_error_cm"):
                paper = paper_value(shelf, mode, measure)
                sim = means[(shelf, mode, measure)]
                rel = relative_to_paper(sim, paper)
                ok = abs(rel) <= TOLERANCE
                kind = "fitted" if mode == "none" else "predicted"
                lines.append(
                    f"{TASK_OF_SHELF[shelf]:<10} {shelf:<6} {mode:<7} {measure:<18} {paper:6.2f} "
                    f"{sim:6.2f} {rel:+7.0%}  {'yes' if ok else 'NO'} ({kind})"
                )
                rows.append({"task": TASK_OF_SHELF[shelf], "shelf": shelf, "mode": mode,
                             "measure": measure, "paper": paper, "simulated": round(sim, 4),
                             "relative": round(rel, 4), "within_30pct": ok, "kind": kind})  # fmt: skip
    return "\n".join(lines), rows


SHIPPED = ROOT / "assets" / "population.json"
"""The file the shipped population reads (``agents.person.default_ranges``)."""
PREDICTIONS = ROOT / "runs" / "calibration" / "population.json"
"""Where ``--predict-only`` writes by default: under ``runs/``, never a shipped file."""


def predict_people(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    """``--predict-only``: the predictions of the ranges of ``--population``, nothing fitted.

    The model of how people use the guides (their reliance) does not act without guides, so the fitted "none" column stays as it was; every
    cell is recomputed with the same people and seeds and written, with the ranges, to
    ``--out`` (under ``runs/`` by default: a prediction never rewrites a shipped file).
    """
    start = time.perf_counter()
    source = args.population
    try:
        existing = json.loads(source.read_text(encoding="utf-8"))
        people = dict(existing["people"])
        ranges = check_ranges(people["ranges"], str(source))
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise SystemExit(f"--predict-only needs the 'people' section of {source}: {exc}") from exc
    evaluator = PeopleEvaluator(
        args.users, args.episodes, args.workers, args.guides, args.demos_per_task
    )
    try:
        means = evaluator.means(ranges, MODES)
    finally:
        evaluator.close()
    table, rows = prediction_table(means)
    print(f"Fig. 4, every cell, {time.perf_counter() - start:.0f} s (ranges of {source}; "
          "single and multi are predictions):")  # fmt: skip
    print(table)
    missed = [f"{r['task']} {r['mode']} {r['measure']}" for r in rows if not r["within_30pct"]]
    print(f"\ncells missing +-30 %: {', '.join(missed) if missed else 'none'}")
    command = " ".join(["scripts/calibrate_population.py",
                        *map(shlex.quote, sys.argv[1:] if argv is None else argv)])  # fmt: skip
    people["predictions"] = rows
    people["predictions_command"] = command
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out, {**existing, "people": people})
    print(f"wrote the ranges of {source} with these predictions to {args.out}")
    return 0


def calibrate_people(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    """Fit the people's route and speed ranges, print the fit and the predictions, write them."""
    start = time.perf_counter()
    evaluator = PeopleEvaluator(
        args.users, args.episodes, args.workers, args.guides, args.demos_per_task
    )
    try:
        x0 = np.log([PEOPLE_START[k] for k in PEOPLE_FITTED])
        simplex = np.vstack([x0, x0 + 0.4 * np.eye(len(x0))])
        if args.budget <= len(x0):
            for x in simplex[: args.budget]:
                evaluator(x)
        else:
            minimize(evaluator, x0, method="Nelder-Mead",
                     options={"maxfev": args.budget, "initial_simplex": simplex, "xatol": 0.02})  # fmt: skip
        centres, fitted, loss = min(evaluator.history, key=lambda h: h[2])
        ranges = people_ranges(centres)
        means = evaluator.means(ranges, MODES)
    finally:
        evaluator.close()
    seconds = time.perf_counter() - start

    print(f"\nbest of {len(evaluator.history)} evaluations (loss {loss:.4f}), {seconds:.0f} s")
    print("fitted centres: " + ", ".join(f"{k} {v:.4f}" for k, v in centres.items()))
    print("\ncalibration (unassisted column only):")
    print(fit_table(fitted))
    table, rows = prediction_table(means)
    print("\nFig. 4, every cell (same people and seeds; single and multi are predictions):")
    print(table)
    missed = [f"{r['task']} {r['mode']} {r['measure']}" for r in rows if not r["within_30pct"]]
    print(f"\ncells missing +-30 %: {', '.join(missed) if missed else 'none'}")

    command = " ".join(["scripts/calibrate_population.py",
                        *map(shlex.quote, sys.argv[1:] if argv is None else argv)])  # fmt: skip
    people = {
        "ranges": {k: [round(ranges[k][0], 6), round(ranges[k][1], 6)] for k in PEOPLE_FITTED},
        "calibration": {
            "command": command,
            "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "paper": "Raiola et al., ISIC 2015, Fig. 4, unassisted column only",
            "task_mapping": dict(TASK_OF_SHELF),
            "not_fitted": ", ".join(k for k in DRAW_RANGES if k not in PEOPLE_FITTED)
            + ": agents.person.DRAW_RANGES (literature ranges; change_of_mind 0, the paper's "
            "protocol)",
            "guides": args.guides
            or f"re-taught at every evaluation by demonstrators drawn from the candidate "
            f"ranges, {args.demos_per_task} demos per task (agents.demonstrators; one world)",
            "fitted_centres": {k: round(v, 6) for k, v in centres.items()},
            "targets": {f"{s}/{m}": v for (s, m), v in TARGETS.items()},
            "fitted": {f"{s}/{m}": round(v, 4) for (s, m), v in fitted.items()},
            "residuals": {
                f"{s}/{m}": round(fitted[(s, m)] - v, 4) for (s, m), v in TARGETS.items()
            },
            "loss": round(loss, 6),
            "evaluations": len(evaluator.history),
            "users": args.users,
            "episodes": args.episodes,
            "population_seed": POPULATION_SEED,
            "seconds": round(seconds, 1),
        },
        "predictions": rows,
    }
    check_ranges(people["ranges"], "fitted ranges")
    existing = json.loads(args.out.read_text(encoding="utf-8")) if args.out.is_file() else {}
    path = write_json_atomic(args.out, {**existing, "people": people})
    print(f"wrote the 'people' section of {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the search, print the fit and write the ranges file."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kind", choices=("people", "scripted"), default="people",
                    help="which population to fit (see the module docstring)")  # fmt: skip
    ap.add_argument("--predict-only", action="store_true",
                    help="with --kind people: recompute only the predictions of --population's "
                    "ranges, written to --out (default runs/calibration/population.json)")  # fmt: skip
    ap.add_argument("--population", type=Path, default=SHIPPED,
                    help="with --predict-only: the ranges file to predict (default: the shipped one)")  # fmt: skip
    ap.add_argument("--budget", type=int, default=80, help="objective evaluations")
    ap.add_argument("--episodes", type=int, default=2, help="episodes per user and shelf")
    ap.add_argument("--users", type=int, default=3,
                    help="calibration users per style (scripted) or in all (people)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--guides", default=None, metavar="FILE",
                    help="with --kind people: one guide library for every evaluation, e.g. "
                    "guides learned from your own demos (default: re-taught at every "
                    "evaluation by demonstrators drawn from the candidate ranges)")  # fmt: skip
    ap.add_argument("--demos-per-task", type=int, default=DEMOS_PER_TASK,
                    help="with --kind people and no --guides: demos per task of each re-taught "
                    f"world (default {DEMOS_PER_TASK}, as the shipped guides)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=None,
                    help="file to write (default: the shipped assets/population.json, or with "
                    "--predict-only runs/calibration/population.json)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = PREDICTIONS if args.predict_only else SHIPPED
    if min(args.budget, args.episodes, args.users, args.workers, args.demos_per_task) < 1:
        ap.error("--budget, --episodes, --users, --workers and --demos-per-task must be >= 1")
    if args.guides is not None:
        if args.kind != "people":
            ap.error("--guides: only with --kind people")
        try:
            gym.make(pvf_gym.ENV_ID, guides=args.guides).close()
        except (OSError, ValueError) as exc:
            print(f"calibrate_population.py: --guides {args.guides}: {exc}", file=sys.stderr)
            return 2
    if args.kind == "people":
        return (predict_people if args.predict_only else calibrate_people)(args, argv)

    start = time.perf_counter()
    evaluator = Evaluator(args.users, args.episodes, args.workers)
    try:
        x0 = np.zeros(len(SCALES))
        simplex = np.vstack([x0, x0 + 0.4 * np.eye(len(SCALES))])
        if args.budget <= len(SCALES):
            for x in simplex[: args.budget]:
                evaluator(x)
        else:
            minimize(
                evaluator,
                x0,
                method="Nelder-Mead",
                options={"maxfev": args.budget, "initial_simplex": simplex, "xatol": 0.02},
            )
    finally:
        evaluator.close()
    scales, fitted, loss = min(evaluator.history, key=lambda h: h[2])
    seconds = time.perf_counter() - start

    print(f"\nbest of {len(evaluator.history)} evaluations (loss {loss:.4f}), {seconds:.0f} s")
    print("scales: " + ", ".join(f"{k} x{v:.3f}" for k, v in scales.items()))
    print(fit_table(fitted))

    spec = scaled_spec(scales)
    command = " ".join(
        [
            "scripts/calibrate_population.py",
            *map(shlex.quote, sys.argv[1:] if argv is None else argv),
        ]
    )
    calibration = {
        "command": command,
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "paper": "Raiola et al., ISIC 2015, Fig. 4, unassisted column only",
        "task_mapping": {shelf: task for shelf, task in TASK_OF_SHELF.items()},
        "targets": {f"{s}/{m}": v for (s, m), v in TARGETS.items()},
        "fitted": {f"{s}/{m}": round(v, 4) for (s, m), v in fitted.items()},
        "residuals": {f"{s}/{m}": round(fitted[(s, m)] - v, 4) for (s, m), v in TARGETS.items()},
        "scales": {k: round(float(v), 4) for k, v in scales.items()},
        "loss": round(loss, 6),
        "evaluations": len(evaluator.history),
        "users_per_style": args.users,
        "episodes": args.episodes,
        "population_seed": POPULATION_SEED,
        "seconds": round(seconds, 1),
    }
    final = PopulationSpec(
        ranges=spec.ranges,
        style_probabilities=spec.style_probabilities,
        style_ranges=spec.style_ranges,
        calibration=calibration,
    )
    people = (
        json.loads(args.out.read_text(encoding="utf-8")).get("people")
        if args.out.is_file()
        else None
    )
    path = save_population_spec(final, args.out)
    if people is not None:
        write_json_atomic(path, {**json.loads(path.read_text(encoding="utf-8")), "people": people})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
