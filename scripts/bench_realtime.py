"""Real-time pacing of ``render_mode="human"``: simulated time over wall time, 10 s episodes.

Opens the viewer (under ``xvfb-run`` when there is no display: the script re-runs itself
there with ``MUJOCO_GL=glfw``), moves the hand on a circle of 10 cm radius at 0.2 Hz so the arm
follows it and the guides' probabilities change as in a trial, and times episodes of 500
steps (10 s simulated) with the wall clock. A paced episode should take 10 s: the ratio is
reported per episode, with the viewer's own figure (over its last second) and how often
the pacing had to re-anchor because a step ran late.

    .venv/bin/python scripts/bench_realtime.py [--episodes 3] [--mode multi]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time

import numpy as np


def main() -> int:
    """Re-run under Xvfb if needed, then time the episodes and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--mode", default="multi", choices=("none", "single", "multi"))
    parser.add_argument("--steps", type=int, default=500, help="steps per episode (500 = 10 s)")
    args = parser.parse_args()
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        if shutil.which("xvfb-run") is None:
            print("no display and no xvfb-run (apt-get install xvfb)", file=sys.stderr)
            return 2
        env = {**os.environ, "MUJOCO_GL": "glfw"}
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", sys.executable, *sys.argv]
        return subprocess.run(cmd, env=env, check=False).returncode

    import gymnasium as gym

    import pvf_gym  # noqa: F401 - registers the env
    from pvf_gym.envs.hand import HandOperator

    env = gym.make("pvf_gym/Cupboard-v0", assistance=args.mode, render_mode="human")
    u = env.unwrapped
    print(f"mode {args.mode}, {args.steps} steps of {u.dt * 1000:.0f} ms per episode, "
          f"DISPLAY={os.environ.get('DISPLAY')}")  # fmt: skip
    ratios = []
    for episode in range(args.episodes):
        obs, info = env.reset(seed=episode, options={"task": "upper"})
        operator = HandOperator(env)
        hand0 = u.scene.hand_position.copy()
        restarts = u.viewer.clock.restarts
        start = time.perf_counter()
        t0 = u.scene.data.time
        for k in range(args.steps):
            phase = 2.0 * np.pi * 0.2 * k * u.dt
            circle = np.array([np.sin(phase), 0.0, 1.0 - np.cos(phase)])
            u.scene.hand_position[:] = hand0 + 0.1 * circle
            obs, _, _, _, info = env.step(operator(obs, info))
        wall = time.perf_counter() - start
        simulated = u.scene.data.time - t0
        ratio = simulated / wall
        ratios.append(ratio)
        print(f"episode {episode}: simulated {simulated:.3f} s in {wall:.3f} s wall: "
              f"real-time factor {ratio:.4f} (viewer, last second "
              f"{u.viewer.clock.realtime_factor:.4f}; re-anchored "
              f"{u.viewer.clock.restarts - restarts} times)")  # fmt: skip
    env.close()
    worst = max(abs(r - 1.0) for r in ratios)
    print(f"real-time factor {min(ratios):.4f}-{max(ratios):.4f} over {len(ratios)} episodes; "
          f"largest deviation from 1: {100 * worst:.2f} % (target <= 5 %)")  # fmt: skip
    return 0 if worst <= 0.05 else 1


if __name__ == "__main__":
    sys.exit(main())
