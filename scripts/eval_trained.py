"""The trained operators beside the people: every table of the trained operators' results page.

    python scripts/eval_trained.py [--operators ppo,sac,ppo_naive,sac_naive] [--episodes 10]
        [--scene-episodes 3] [--users 4] [--people-episodes 3] [--workers 2] [--out DIR]

Runs each trained operator (``agents.load(name)``) on ``pvf_gym/Cupboard-v0`` for
``--episodes`` seeded episodes per task and mode, and on every other registered scene for
``--scene-episodes``; the population (``agents.population_member``, ``--users`` people,
``--people-episodes`` each) on ``Cupboard-v0``. Seeds are 0, 1, ... per (operator, task,
mode), the same for every operator. Prints, as Markdown:

1. success per mode and scene, per operator;
2. on ``Cupboard-v0``, the tracking error with one guide against the unassisted one, per
   shelf (the issue's target: single ≤ 0.8 × none);
3. Fig. 4's 12 cells (time and error, two shelves, three modes) for the population and each
   operator, the relative difference from the paper, and how many are within ±30 %;
4. naive against practised in "multi": success, time and error per scene.

Every episode is written to ``OUT/episodes.csv``. Each worker pins torch and BLAS to one
thread.
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
import time
from collections.abc import Sequence
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MODES = ("none", "single", "multi")
TOLERANCE = 0.30
NAIVE = {"ppo": "ppo_naive", "sac": "sac_naive"}
"""Each practised operator's naive counterpart (trained in "none" only)."""


def _job(job: tuple[str, str, int, int]) -> list[dict[str, Any]]:
    """Every episode of one operator (a shipped name, or ``user<i>`` of the population) on one scene."""
    name, env_id, episodes, users = job
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    import gymnasium as gym
    import torch

    import agents
    import pvf_gym  # noqa: F401
    from pvf_gym.benchmark import run_episode
    from pvf_gym.benchmark.measures import episode_measures
    from pvf_gym.benchmark.operator import bind_operator

    torch.set_num_threads(1)
    if name.startswith("user"):
        operator: Any = agents.population_member(int(name[4:]), users)
        group = "population"
    else:
        operator = agents.load(name)
        group = name
    rows = []
    for mode in MODES:
        env = gym.make(env_id, assistance=mode)
        bind_operator(operator, env)
        for task in env.unwrapped.tasks:
            for seed in range(episodes):
                log = run_episode(env, operator, seed=seed, task=task)
                m = episode_measures(log, mode)
                rows.append({"operator": group, "who": name, "env_id": env_id, "mode": mode,
                             "task": task, "seed": seed, "success": bool(log.success),
                             "time_s": float(m["time_s"]),
                             "tracking_error_cm": float(m["tracking_error_cm"]),
                             "collisions": int(log.n_collisions)})  # fmt: skip
        env.close()
    return rows


def mean(rows: list[dict[str, Any]], key: str) -> float:
    return float(np.mean([r[key] for r in rows])) if rows else float("nan")


def success_table(rows: list[dict[str, Any]], operators: Sequence[str], scenes: Sequence[str]) -> str:
    lines = ["| operator | scene | none | single | multi |", "|---|---|---|---|---|"]
    for op in operators:
        for scene in scenes:
            cells = []
            for mode in MODES:
                sel = [r for r in rows if r["operator"] == op and r["env_id"] == scene
                       and r["mode"] == mode]  # fmt: skip
                cells.append(f"{100 * mean(sel, 'success'):.0f} % ({len(sel)})" if sel else "-")
            lines.append(f"| {op} | `{scene}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def error_table(rows: list[dict[str, Any]], operators: Sequence[str], env_id: str) -> str:
    lines = ["| operator | shelf | error none | error single | single / none | ≤ 0.8 |",
             "|---|---|---|---|---|---|"]
    for op in operators:
        for shelf in ("upper", "lower"):
            e = {mode: mean([r for r in rows if r["operator"] == op and r["env_id"] == env_id
                             and r["task"] == shelf and r["mode"] == mode], "tracking_error_cm")
                 for mode in ("none", "single")}  # fmt: skip
            ratio = e["single"] / e["none"]
            lines.append(f"| {op} | {shelf} | {e['none']:.2f} cm | {e['single']:.2f} cm | "
                         f"{ratio:.2f} | {'yes' if ratio <= 0.8 else 'no'} |")  # fmt: skip
    return "\n".join(lines)


def fig4_table(rows: list[dict[str, Any]], groups: Sequence[str], env_id: str) -> str:
    from pvf_gym.benchmark.report import PAPER_FIG4, paper_tasks

    mapping = paper_tasks(("upper", "lower"), {}, env_id)
    head = "| paper task | shelf | mode | measure | paper | " + " | ".join(groups) + " |"
    lines = [head, "|" + "---|" * (5 + len(groups))]
    hits = dict.fromkeys(groups, 0)
    for paper_task, shelf in sorted(mapping.items()):
        for i, mode in enumerate(MODES):
            for measure in ("time_s", "tracking_error_cm"):
                paper = PAPER_FIG4[measure][paper_task][i]
                cells = []
                for g in groups:
                    sel = [r for r in rows if r["operator"] == g and r["env_id"] == env_id
                           and r["task"] == shelf and r["mode"] == mode]  # fmt: skip
                    sim = mean(sel, measure)
                    rel = (sim - paper) / paper
                    ok = abs(rel) <= TOLERANCE
                    hits[g] += ok
                    cells.append(f"{sim:.2f} ({rel:+.0%}{'' if ok else ' ✗'})")
                lines.append(f"| {paper_task} | {shelf} | {mode} | {measure} | {paper:.1f} | "
                             + " | ".join(cells) + " |")  # fmt: skip
    lines.append("| | | | cells within ±30 % | | " + " | ".join(f"{hits[g]} / 12" for g in groups)
                 + " |")  # fmt: skip
    return "\n".join(lines)


def naive_table(rows: list[dict[str, Any]], operators: Sequence[str], scenes: Sequence[str]) -> str:
    lines = ["| scene | operator | kind | success | time | error |", "|---|---|---|---|---|---|"]
    for scene in scenes:
        for practised, naive in NAIVE.items():
            for op, kind in ((practised, "practised"), (naive, "naive")):
                if op not in operators:
                    continue
                sel = [r for r in rows if r["operator"] == op and r["env_id"] == scene
                       and r["mode"] == "multi"]  # fmt: skip
                lines.append(f"| `{scene}` | {op} | {kind} | {100 * mean(sel, 'success'):.0f} % | "
                             f"{mean(sel, 'time_s'):.2f} s | {mean(sel, 'tracking_error_cm'):.2f} cm |")  # fmt: skip
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--operators", default="ppo,sac,ppo_naive,sac_naive")
    parser.add_argument("--episodes", type=int, default=10, help="per task and mode, Cupboard-v0")
    parser.add_argument("--scene-episodes", type=int, default=3, help="per task and mode, other scenes")
    parser.add_argument("--users", type=int, default=4)
    parser.add_argument("--people-episodes", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "eval_trained")
    args = parser.parse_args(argv)
    import agents
    import pvf_gym

    operators = [o for o in args.operators.split(",") if o]
    unknown = [o for o in operators if o not in agents.available()]
    if unknown:
        parser.error(f"unknown operators {unknown}; shipped: {agents.available()}")
    scenes = [pvf_gym.ENV_ID, *pvf_gym.SCENE_ENVS]
    jobs = [(op, scene, args.episodes if scene == pvf_gym.ENV_ID else args.scene_episodes, 0)
            for op in operators for scene in scenes]  # fmt: skip
    jobs += [(f"user{i}", pvf_gym.ENV_ID, args.people_episodes, args.users) for i in range(args.users)]
    start = time.perf_counter()
    with get_context("spawn").Pool(args.workers) as pool:
        rows = [r for part in pool.imap(_job, jobs) for r in part]
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "episodes.csv", "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    command = shlex.join(["python", "scripts/eval_trained.py", *(sys.argv[1:] if argv is None else argv)])
    print(f"`{command}`: {len(rows)} episodes in {time.perf_counter() - start:.0f} s; seeds 0.. per "
          f"operator, task and mode ({args.episodes} on {pvf_gym.ENV_ID}, {args.scene_episodes} "
          f"elsewhere; the population: {args.users} people × {args.people_episodes}).")  # fmt: skip
    print("\n#### Success per mode and scene (episodes in brackets)\n")
    print(success_table(rows, operators, scenes))
    print(f"\n#### Tracking error, one guide against none, `{pvf_gym.ENV_ID}`\n")
    print(error_table(rows, operators, pvf_gym.ENV_ID))
    print(f"\n#### Fig. 4's 12 cells, `{pvf_gym.ENV_ID}` (simulated, relative to the paper)\n")
    print(fig4_table(rows, ["population", *operators], pvf_gym.ENV_ID))
    print('\n#### Naive against practised in "multi"\n')
    print(naive_table(rows, operators, scenes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
