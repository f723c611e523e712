"""``pvf train --backend ray``: independent training runs as Ray tasks, one model per task.

    pvf train --backend ray --algos ppo,sac --seeds 0,1,2 --timesteps 300000 --out runs/grid
    pvf train --backend ray --ray-address auto --seeds 0,1 --out runs/seeds   # a cluster

Every (algorithm, seed) pair of ``--algos`` × ``--seeds`` is one run of exactly what
``pvf train`` does with the other flags, in its own folder ``OUT/<algo>_seed<seed>``
(``run.json``, checkpoints, ``model.zip``, ``model.json``, as today), so each run can be
resumed, loaded and evaluated alone. Runs share nothing, so they are Ray tasks rather than
actors. A task asks for as many CPUs as the run's env processes (``--n-envs`` with
``--vec-env subproc``, else one), at most the cluster's, so Ray never starts more runs than
the cores can carry. Without ``--backend ray`` the same grid runs one after another here.
"""

from __future__ import annotations

import argparse
import copy
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

RunFn = Callable[[argparse.Namespace], int]


def grid_args(args: argparse.Namespace) -> list[argparse.Namespace]:
    """One namespace per (algo, seed): the flags of ``args`` with that algo, seed and folder."""
    algos = args.algos or ([args.algo] if args.algo else [])
    if not algos:
        raise ValueError("--algo or --algos is required for a grid of runs")
    seeds = args.seeds or [args.seed]
    if args.resume is not None:
        raise ValueError(
            "--resume continues one run; give it without --backend ray/--seeds/--algos"
        )
    root = Path(args.out or "runs/train_grid")
    runs = []
    for algo in algos:
        for seed in seeds:
            ns = copy.copy(args)
            ns.algo, ns.seed, ns.backend, ns.algos, ns.seeds = algo, seed, "local", [], []
            ns.out = root / f"{algo}_seed{seed}"
            runs.append(ns)
    return runs


def _run_one(run: RunFn, ns: argparse.Namespace, search_path: str) -> str:
    """One training run in a Ray worker: the driver's folder first on sys.path, then train."""
    import sys

    if search_path not in sys.path and os.path.isdir(search_path):
        sys.path.insert(0, search_path)
    run(ns)
    return str(ns.out)


def cpus_per_run(ns: argparse.Namespace) -> int:
    """The processes a run keeps busy: its env workers with subproc, else the learner only."""
    return max(int(ns.n_envs), 1) if ns.vec_env == "subproc" else 1


def train_grid(args: argparse.Namespace, run: RunFn) -> int:
    """Run every (algo, seed) of ``args`` (see the module docstring); 0 when all finished."""
    from pvf_gym.benchmark.backends import connect_ray

    runs = grid_args(args)
    if args.backend != "ray":
        for ns in runs:
            run(ns)
        return 0
    connection = connect_ray(args.ray_address)
    ray = connection.ray
    try:
        cpus = min(cpus_per_run(runs[0]), connection.cpus())
        task = ray.remote(num_cpus=cpus, max_retries=0)(_run_one)
        refs = {task.remote(run, ns, os.getcwd()): ns for ns in runs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                print(f"finished: {ray.get(ref)}/model.json")
    finally:
        connection.close()
    print(f"{len(runs)} runs in {Path(args.out or 'runs/train_grid')}/")
    return 0


def grid_requested(args: Any) -> bool:
    """Whether ``pvf train`` was asked for more than the one run it does by itself."""
    return args.backend == "ray" or len(args.seeds) > 1 or len(args.algos) > 1
