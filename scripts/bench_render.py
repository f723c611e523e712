"""``rgb_array`` frame time of ``pvf_gym/Cupboard-v0`` beside Gymnasium's ``Pusher-v5``, one run.

    MUJOCO_GL=egl .venv/bin/python scripts/bench_render.py [--frames 20] [--rounds 5]

Each env renders at the same size (640x480 by default) with ``render_mode="rgb_array"``:
Pusher-v5, Cupboard-v0 with its guide markers (the default, ``show_guides=True``) and without
(``show_guides=False``). The envs take turns, ``--frames`` frames each per round, so all three
see the same machine load; only ``render()`` is timed (an env step between frames moves the
arm, untimed). It prints the median over rounds of the time per frame and Cupboard/Pusher
(goal <= 2). Rendering here is CPU-only OpenGL (EGL), so the figures depend on the machine
and its load; compare the ratios. ``MUJOCO_GL`` defaults to ``egl``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import pvf_gym  # noqa: E402

GOAL_RATIO = 2.0
"""Cupboard's frame time with the guide markers at most this multiple of Pusher-v5's."""


def frame_seconds(env: gym.Env, frames: int, rng: np.random.Generator) -> float:
    """Mean wall time of ``env.render()`` over ``frames`` frames, each after one random step."""
    total = 0.0
    for _ in range(frames):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.3)
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 31)))
        start = time.perf_counter()
        frame = env.render()
        total += time.perf_counter() - start
        assert frame is not None and frame.ndim == 3
    return total / frames


def main() -> None:
    """Render in interleaved rounds and print the per-frame medians and the ratio."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=20, help="frames per env and round")
    parser.add_argument("--rounds", type=int, default=5, help="rounds (the median is shown)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    args = parser.parse_args()
    size = {"render_mode": "rgb_array", "width": args.width, "height": args.height}
    envs = {
        "Pusher-v5": gym.make("Pusher-v5", **size),
        "Cupboard-v0": gym.make(pvf_gym.ENV_ID, **size),
        "Cupboard-v0, show_guides=False": gym.make(pvf_gym.ENV_ID, show_guides=False, **size),
    }
    rng = np.random.default_rng(0)
    for env in envs.values():
        env.reset(seed=0)
        env.action_space.seed(0)
        env.render()  # the renderer's GL context and buffers are made at the first frame
    times: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.rounds):
        for name, env in envs.items():
            times[name].append(frame_seconds(env, args.frames, rng))
    median = {name: statistics.median(t) for name, t in times.items()}
    print(
        f"rgb_array at {args.width}x{args.height}, {args.rounds} rounds of {args.frames} frames, "
        f"MUJOCO_GL={os.environ['MUJOCO_GL']}"
    )
    for name, seconds in median.items():
        spread = f"{1e3 * min(times[name]):.1f}-{1e3 * max(times[name]):.1f}"
        print(f"  {name:<32} {1e3 * seconds:7.1f} ms per frame (rounds: {spread} ms)")
    pusher = median["Pusher-v5"]
    ratio = median["Cupboard-v0"] / pusher
    bare = median["Cupboard-v0, show_guides=False"] / pusher
    verdict = "met" if ratio <= GOAL_RATIO else "not met"
    print(f"Cupboard/Pusher: {ratio:.2f} with the guides (goal <= {GOAL_RATIO:g}: {verdict}), "
          f"{bare:.2f} without")  # fmt: skip
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
