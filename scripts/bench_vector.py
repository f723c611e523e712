"""Env-steps/s of the native batched vector env beside Gymnasium's SyncVectorEnv, in one run.

    .venv/bin/python scripts/bench_vector.py [--steps 200] [--rounds 5] [--sizes 1,2,4,8,16]
                                             [--async]

For each N it builds ``gym.make_vec(..., vectorization_mode=...)`` as the native env with
one thread, with one thread per core, with the default (threads chosen by timing, see
``pvf_gym.envs.threads``), and as ``SyncVectorEnv``; then it times ``--rounds`` rounds of
``--steps`` vector steps on each, interleaved round by round, so every variant meets the
same machine load, and reports the median round. Actions are seeded uniform in the action
box; episodes autoreset as they end (500 steps). Env-steps/s = N × steps / wall time.
``--async`` adds ``AsyncVectorEnv`` (one process per copy, so above 2 copies it
oversubscribes a 2-core machine). The ratios are what to compare across machines.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import gymnasium as gym
import numpy as np

import pvf_gym


def _variants(n: int, with_async: bool) -> dict[str, Any]:
    """The vector envs compared at ``n`` copies, reset and warmed up."""
    cores = os.cpu_count() or 1
    envs: dict[str, Any] = {
        "native 1 thread": gym.make_vec(pvf_gym.ENV_ID, n, num_threads=1),
        f"native {min(cores, n)} threads": gym.make_vec(pvf_gym.ENV_ID, n, num_threads=cores),
        "native default": gym.make_vec(pvf_gym.ENV_ID, n),
        "sync": gym.make_vec(pvf_gym.ENV_ID, n, vectorization_mode="sync"),
    }
    if with_async:
        envs["async"] = gym.make_vec(pvf_gym.ENV_ID, n, vectorization_mode="async")
    warm = np.random.default_rng(1).uniform(-1.0, 1.0, (20, n, 3)).astype(np.float32)
    for env in envs.values():
        env.reset(seed=0)
        for a in warm:
            env.step(a)
    return envs


def measure(n: int, steps: int, rounds: int, with_async: bool) -> dict[str, float]:
    """Median env-steps/s over ``rounds`` interleaved rounds, per variant."""
    envs = _variants(n, with_async)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 3)).astype(np.float32)
    rates: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(rounds):
        for name, env in envs.items():
            start = time.perf_counter()
            for a in actions:
                env.step(a)
            rates[name].append(n * steps / (time.perf_counter() - start))
    for env in envs.values():
        env.close()
    return {name: float(np.median(r)) for name, r in rates.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200, help="vector steps per round")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds per variant")
    parser.add_argument("--sizes", default="1,2,4,8,16", help="comma-separated N")
    parser.add_argument("--async", dest="with_async", action="store_true",
                        help="also time AsyncVectorEnv")  # fmt: skip
    args = parser.parse_args()
    sizes = [int(v) for v in args.sizes.split(",")]
    print(f"load average {os.getloadavg()[0]:.2f} at start, {os.cpu_count()} cores")
    for n in sizes:
        rates = measure(n, args.steps, args.rounds, args.with_async)
        sync = rates["sync"]
        cells = "  ".join(f"{name} {rate:7.0f}/s ({rate / sync:4.2f}x)" for name, rate in
                          rates.items() if name != "sync")  # fmt: skip
        print(f"N={n:>2}  sync {sync:7.0f}/s  {cells}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
