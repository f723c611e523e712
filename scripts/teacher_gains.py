"""The route teacher in "none" mode under a person's limits, with and without the arm's damping.

Why the limits include the arm's intrinsic damping (:mod:`agents.limits`): a controller
that sees only 150 ms old observations and may change its force by 4 N per step must
stop a several-kilogram wrist in front of a shelf. This script runs the teacher
(:mod:`agents.route`) at several gain settings, each with no damping and with the
default 30 N·s/m acting on the present velocity, on seeded episodes per shelf, and prints
success, time, collisions and tracking error::

    .venv/bin/python scripts/teacher_gains.py [--episodes 10]
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.limits import DEFAULT_ARM_DAMPING_NS_PER_M, Limits
from agents.route import RouteTeacher
from agents.trained import LimitedOperator
from pvf_gym.benchmark import run_episode

GAINS = [  # (stiffness N/m, damping N·s/m, cruise speed m/s)
    (300.0, 10.0, 0.2),
    (300.0, 40.0, 0.3),
    (500.0, 40.0, 0.15),
    (200.0, 60.0, 0.1),
]


def main() -> None:
    """Print one row per gain setting and arm damping."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=10, help="per shelf (default 10)")
    args = parser.parse_args()
    env = gym.make(pvf_gym.ENV_ID, assistance="none")
    base = env.unwrapped
    print(
        "| K N/m | D N·s/m | speed m/s | arm damping N·s/m | success | time s | collisions | error cm |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for (k, d, speed), b in itertools.product(GAINS, (0.0, DEFAULT_ARM_DAMPING_NS_PER_M)):
        teacher = RouteTeacher.from_env(env, stiffness=k, damping=d, speed=speed)
        limits = Limits(arm_damping_ns_per_m=b)
        operator = LimitedOperator(teacher, limits, base.dt, base.max_force)
        logs = [
            run_episode(env, operator, seed=10_000 + i, task=task)
            for task in base.tasks
            for i in range(args.episodes)
        ]
        print(
            f"| {k:g} | {d:g} | {speed:g} | {b:g} | {np.mean([g.success for g in logs]):.0%} | "
            f"{np.mean([g.duration for g in logs]):.2f} | "
            f"{np.mean([g.n_collisions for g in logs]):.1f} | "
            f"{100 * np.mean([g.tracking_errors.mean() for g in logs]):.2f} |",
            flush=True,
        )
    env.close()


if __name__ == "__main__":
    main()
