"""Env-steps/s of the native batched vector env beside Gymnasium's Sync/AsyncVectorEnv.

    .venv/bin/python scripts/bench_vector.py [--steps 400] [--sizes 1,2,8,16]

One run measures, for each N, ``gym.make_vec(..., vectorization_mode=...)`` in the three
modes on the same random actions (uniform in the action box, seeded), after a warm-up
that includes the compiled code's first call; episodes autoreset as they end (500 steps).
Env-steps/s = N × vector steps / wall time. AsyncVectorEnv runs one process per copy, so
above 2 copies it oversubscribes this 2-core machine; it is shown as Gymnasium ships it.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import pvf_gym

MODES = ("vector_entry_point", "sync", "async")


def steps_per_second(mode: str, n: int, steps: int, warmup: int = 20) -> float:
    """Env-steps/s of ``n`` copies in ``mode`` over ``steps`` vector steps."""
    env = gym.make_vec(pvf_gym.ENV_ID, num_envs=n, vectorization_mode=mode)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (warmup + steps, n, 3)).astype(np.float32)
    for a in actions[:warmup]:
        env.step(a)
    start = time.perf_counter()
    for a in actions[warmup:]:
        env.step(a)
    seconds = time.perf_counter() - start
    env.close()
    return n * steps / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=400, help="timed vector steps per case")
    parser.add_argument("--sizes", default="1,2,8,16", help="comma-separated N")
    args = parser.parse_args()
    sizes = [int(v) for v in args.sizes.split(",")]
    print(f"load average {os.getloadavg()[0]:.2f} at start, {os.cpu_count()} cores")
    print(f"{'N':>3} {'native':>10} {'sync':>10} {'async':>10} {'native/sync':>12}")
    for n in sizes:
        rates = {mode: steps_per_second(mode, n, args.steps) for mode in MODES}
        native, sync = rates["vector_entry_point"], rates["sync"]
        print(
            f"{n:>3} {native:>10.0f} {sync:>10.0f} {rates['async']:>10.0f} {native / sync:>12.2f}"
        )
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
