"""Peak RSS of a benchmark worker with the default operators (people, ppo, sac), one run.

    .venv/bin/python scripts/bench_memory.py [--users 4 --episodes 10 --workers 2]

Runs ``pvf benchmark``'s default design (``--users`` people and the two shipped trained
operators, 2 tasks × 3 modes × ``--episodes``) on ``--workers`` local workers at the
default batch, into a temporary folder, and prints the wall time and the largest peak RSS
(``VmHWM``) of a worker, read from ``/proc`` while they run (``bench_benchmark.PeakRss``).
The trained operators act in numpy (``pvf_gym.numpy_policy``), so no worker imports torch.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pvf_gym.benchmark.design import make_design
from pvf_gym.benchmark.runner import DEFAULT_BATCH, Job, check_env, run_jobs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_benchmark import MODES, PeakRss  # noqa: E402


def main() -> None:
    # Imported here, not above: each spawned worker re-imports this script, and the CLI
    # would bring the report's plotting libraries into workers that `pvf benchmark`'s own
    # workers do not load (pvf_gym.console).
    from pvf_gym.cli.benchmark import DEFAULT_OPERATORS, operator_specs

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--users", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if min(args.users, args.episodes, args.workers) < 1:
        parser.error("--users, --episodes and --workers must be >= 1")
    specs = operator_specs(DEFAULT_OPERATORS, args.users, 0)
    design = make_design(specs, check_env({}, "none"), MODES, args.episodes, 0)
    with tempfile.TemporaryDirectory() as tmp, PeakRss(ray_actors=False) as peaks:
        start = time.perf_counter()
        done, _ = run_jobs([Job(Path(tmp) / "benchmark", design)], specs, args.workers,
                           batch=DEFAULT_BATCH)  # fmt: skip
        wall = time.perf_counter() - start
    assert done
    torch = "imported" if "torch" in sys.modules else "not imported"
    print(f"{len(design)} episodes, operators {DEFAULT_OPERATORS}, {args.workers} local workers, "
          f"batch {DEFAULT_BATCH}: {wall:.1f} s; peak worker RSS {peaks.largest_mb():.0f} MB; "
          f"torch {torch} in the driver; load {os.getloadavg()[0]:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
