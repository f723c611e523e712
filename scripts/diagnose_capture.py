"""Why the paper's weighting captured people, and what of the people's model changes that.

    .venv/bin/python scripts/diagnose_capture.py [--users 8] [--episodes 5] [--seed 0]
        [--env-id pvf_gym/Cupboard-v0] [--guides FILE] [--workers 2]

The same people (the shipped population, ``--seed``), the same episode seeds, on
``--env-id`` (any registered scene; ``--guides`` replaces its library, e.g. the people's
own from ``scripts/make_scene_guides.py``) in "single" and "multi", once as drawn and once
with each mechanism of how a person may meet a pull fixed:

* ``as drawn``: the shipped people (``cocontraction`` drawn from 1-3);
* ``co-contraction 2.5``: everyone's stiffness along a pull away from their way rises to
  2.5 × K_h, within the 2-3 that selective co-contraction reaches (Burdet et al., Nature
  2001), up to the person's ``strength``;
* ``co-contraction 2.5, comfort force only``: also ``strength = comfort_force``.

It prints, per variant, mode and shelf: success, mean time and error, the time another
guide holds the weight (``wrong_guide_s``), collision events, and how many multi episodes
failed with another guide holding the weight at the end; and, for the guides, the
probability of each guide at reset before anyone pushes (median over the episodes).
Nothing here reads the guides for the people: they are the env's, as in the benchmark.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from multiprocessing import get_context
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import pvf_gym  # noqa: E402
from agents.person import Person, population_member  # noqa: E402
from pvf_gym.benchmark import run_episode  # noqa: E402
from pvf_gym.benchmark.measures import episode_measures  # noqa: E402

VARIANTS: dict[str, dict[str, float | str]] = {
    "as drawn": {},
    "co-contraction 2.5": {"cocontraction": 2.5},
    "co-contraction 2.5, comfort force only": {"cocontraction": 2.5, "strength": "comfort"},
}
"""Variant → the parameters it replaces: a number, or ``comfort`` for the person's own
``comfort_force`` (so the person never pushes harder than in their own reach)."""
MODES = ("single", "multi")


def variant_person(person: Person, changes: dict[str, float | str]) -> Person:
    """``person`` with the variant's parameters replaced, the habit and name kept."""
    values = {name: person.params.comfort_force if how == "comfort" else float(how)
              for name, how in changes.items()}  # fmt: skip
    return Person(replace(person.params, **values), habit=person.habit, name=person.name)


def _user_rows(job: tuple[int, int, int, int, str, str | None]) -> list[dict[str, Any]]:
    """Every episode of one user in every variant, mode and shelf."""
    index, users, seed, episodes, env_id, guides = job
    kwargs = {} if guides is None else {"guides": guides}
    envs = {m: gym.make(env_id, assistance=m, **kwargs) for m in MODES}
    rows = []
    base = population_member(index, users, seed)
    for variant, changes in VARIANTS.items():
        person = variant_person(base, changes)
        for mode, env in envs.items():
            person.bind(env)
            for task in env.unwrapped.tasks:
                for e in range(episodes):
                    log = run_episode(env, person, seed=10_000 * index + 100 * e + 7, task=task)
                    m = episode_measures(log, mode)
                    final = m.get("final_guide") or ""
                    rows.append({"variant": variant, "mode": mode, "task": task, **m,
                                 "captured": (not m["success"]) and final not in ("", task)})  # fmt: skip
    for env in envs.values():
        env.close()
    return rows


def start_probabilities(env_id: str, guides: str | None, episodes: int) -> dict[str, float]:
    """Median probability of each guide at reset in "multi", before anyone pushes."""
    kwargs = {} if guides is None else {"guides": guides}
    env = gym.make(env_id, assistance="multi", **kwargs)
    names = env.unwrapped.tasks
    probs = np.array([env.reset(seed=s)[1]["guide_probabilities"] for s in range(episodes)])
    env.close()
    return {n: float(np.median(probs[:, i])) for i, n in enumerate(names)}


def table(rows: list[dict[str, Any]]) -> str:
    """One line per variant, mode and shelf."""
    lines = ["| people | mode | shelf | success [%] | time [s] | error [cm] | another guide "
             "holds the weight [s] | collision events | failed, another guide holding |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    for variant in VARIANTS:
        for mode in MODES:
            for task in tasks:
                sel = [r for r in rows if (r["variant"], r["mode"], r["task"]) == (variant, mode, task)]
                mean = {k: float(np.mean([r[k] for r in sel]))
                        for k in ("success", "time_s", "tracking_error_cm", "wrong_guide_s",
                                  "n_collisions")}  # fmt: skip
                captured = sum(bool(r["captured"]) for r in sel)
                lines.append(f"| {variant} | {mode} | {task} | {100 * mean['success']:.1f} | "
                             f"{mean['time_s']:.2f} | {mean['tracking_error_cm']:.2f} | "
                             f"{mean['wrong_guide_s']:.2f} | {mean['n_collisions']:.2f} | "
                             f"{captured}/{len(sel)} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run every variant and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--users", type=int, default=8, help="people of the shipped population")
    ap.add_argument("--episodes", type=int, default=5, help="episodes per shelf and mode")
    ap.add_argument("--seed", type=int, default=0, help="the population's seed")
    ap.add_argument("--env-id", default=pvf_gym.ENV_ID, choices=(pvf_gym.ENV_ID, *pvf_gym.SCENE_ENVS),
                    help=f"a registered scene (default {pvf_gym.ENV_ID})")  # fmt: skip
    ap.add_argument("--guides", default=None, help="a guide library (default: the scene's)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if min(args.users, args.episodes, args.workers) < 1:
        ap.error("--users, --episodes and --workers must be >= 1")
    jobs = [(i, args.users, args.seed, args.episodes, args.env_id, args.guides)
            for i in range(args.users)]  # fmt: skip
    with get_context("spawn").Pool(args.workers) as pool:
        rows = [r for user in pool.map(_user_rows, jobs) for r in user]
    start = start_probabilities(args.env_id, args.guides, 40)
    print("Probability of each guide at reset, before anyone pushes (median of 40 resets): "
          + ", ".join(f"{k} {v:.3f}" for k, v in start.items()))  # fmt: skip
    print()
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
