"""Episodes/s of a benchmark design on 1 and 2 workers, local pool and Ray, one run.

    .venv/bin/python scripts/bench_scale.py [--users 20 --episodes 20]   # 2,400 episodes

For each backend and worker count it runs the same design (the calibrated population, 2
tasks × 3 modes) into a fresh folder and reports the wall time, every worker's start-up
(from asking for the worker to its first env and operator built: a fresh interpreter,
imports, loading the compiled code; :class:`~pvf_gym.benchmark.backends.RunStats`), and
the episode rate after start-up. Ray's own start (``ray.init``, a local instance) is
timed apart. All runs must write the same ``episodes.csv`` bytes; the script checks it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from pvf_gym.benchmark.backends import connect_ray
from pvf_gym.benchmark.design import make_design, population_specs
from pvf_gym.benchmark.runner import Job, check_env, run_jobs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--users", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--backends", default="local,ray")
    args = parser.parse_args()
    specs = population_specs(args.users, 0)
    tasks = check_env({}, "none")
    design = make_design(specs, tasks, ("none", "single", "multi"), args.episodes, 0)
    print(f"{len(design)} episodes; {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}")
    print(f"{'backend':<7} {'workers':>7} {'wall s':>8} {'start-up s (per worker)':>24} "
          f"{'episodes/s':>11} {'after start-up':>15}")  # fmt: skip
    outputs = []
    rates: dict[tuple[str, int], float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for backend in args.backends.split(","):
            if backend == "ray":
                start = time.perf_counter()
                connection = connect_ray(None, max(int(w) for w in args.workers.split(",")))
                print(f"ray.init (local instance): {time.perf_counter() - start:.1f} s")
            for workers in (int(w) for w in args.workers.split(",")):
                out = Path(tmp) / f"{backend}_{workers}"
                start = time.perf_counter()
                done, stats = run_jobs([Job(out, design)], specs, workers, backend=backend)
                wall = time.perf_counter() - start
                assert done
                startup = max(stats.startup_s)
                rate = len(design) / (wall - startup)
                rates[(backend, workers)] = rate
                ups = ", ".join(f"{s:.1f}" for s in stats.startup_s)
                print(f"{backend:<7} {workers:>7} {wall:>8.1f} {ups:>24} "
                      f"{len(design) / wall:>11.1f} {rate:>15.1f}")  # fmt: skip
                outputs.append((out / "episodes.csv").read_bytes())
            if backend == "ray":
                connection.close()
    assert all(o == outputs[0] for o in outputs), "episodes.csv differs between runs"
    print("episodes.csv byte-identical across all runs")
    for backend in args.backends.split(","):
        if (backend, 1) in rates and (backend, 2) in rates:
            print(f"{backend}: 2 workers / 1 worker (after start-up) = "
                  f"{rates[(backend, 2)] / rates[(backend, 1)]:.2f}")  # fmt: skip
    print(f"load {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
