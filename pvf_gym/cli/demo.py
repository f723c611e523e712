"""``pvf demo``: one episode per assistance mode with a straight scripted push.

``--video FILE.mp4`` also renders the three episodes (``rgb_array``, collected by Gymnasium's
``RenderCollection``) and writes them one after the other into one mp4, at the env's 50 Hz.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
from gymnasium.wrappers import RenderCollection

from agents import StraightPushOperator
from pvf_gym import ENV_ID
from pvf_gym.benchmark import run_episode
from pvf_gym.control import ASSISTANCE_MODES
from pvf_gym.video import MISSING_VIDEO, have_video, write_mp4
from pvf_gym.viz import cupboard_boxes, plot_trajectories


def _size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` in pixels, each even (H.264's colour planes) and at least 16."""
    width, sep, height = text.lower().partition("x")
    try:
        size = (int(width), int(height))
    except ValueError:
        size = (0, 0)
    if not sep or min(size) < 16 or size[0] % 2 or size[1] % 2:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected WIDTHxHEIGHT, even numbers >= 16, e.g. 640x480"
        )
    return size


def add_parser(sub: Any) -> None:
    """Register the ``demo`` subcommand."""
    p = sub.add_parser("demo", help="one episode per assistance mode, table and figure")
    p.add_argument("--task", default=None,
                   help="a task of the env (its guides' names; default: the first)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="episode seed, the same in every mode")
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    p.add_argument("--video", type=Path, default=None, metavar="FILE.mp4",
                   help="also record the three episodes, one after the other, into this mp4 "
                   "(needs the 'video' extra)")  # fmt: skip
    p.add_argument("--video-size", type=_size, default=(640, 480), metavar="WxH",
                   help="frame size of --video, pixels (default 640x480)")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the three episodes, print the table and write ``trajectories.png``."""
    logs = []
    rails: list[Any] = []
    names: list[str] = []
    boxes: list[Any] = []
    if args.video is not None and args.video.suffix.lower() != ".mp4":
        print(f"pvf demo: --video {args.video}: the file name must end in .mp4", file=sys.stderr)
        return 2
    if args.video is not None and not have_video():
        print(f"pvf demo: --video: {MISSING_VIDEO}", file=sys.stderr)
        return 2
    try:
        task = args.task or gym.make(ENV_ID).unwrapped.tasks[0]
        gym.make(ENV_ID, task=task)
    except ValueError as exc:
        print(f"pvf demo: {exc}", file=sys.stderr)
        return 2
    frames: list[Any] = []
    spans: list[str] = []
    for mode in ASSISTANCE_MODES:
        if args.video is None:
            env = gym.make(ENV_ID, assistance=mode, task=task)
        else:
            width, height = args.video_size
            env = RenderCollection(gym.make(ENV_ID, assistance=mode, task=task,
                                            render_mode="rgb_array", width=width, height=height))  # fmt: skip
        operator = StraightPushOperator(max_force=env.unwrapped.max_force)
        logs.append(run_episode(env, operator, seed=args.seed))
        if args.video is not None:
            start = len(frames) / env.metadata["render_fps"]
            frames += env.render()
            spans.append(f"{mode} {start:.1f}-{len(frames) / env.metadata['render_fps']:.1f} s")
        if not rails:
            rails, names = env.unwrapped.rails, env.unwrapped.guide_names
            scene = env.unwrapped.scene
            boxes = cupboard_boxes(scene.model, scene.data)
            goal = env.unwrapped.task_goal(task)
        env.close()

    print(f"task '{task}', straight scripted push, seed {args.seed}")
    print(
        f"{'mode':<8} {'success':>7} {'time [s]':>9} {'mean err [cm]':>14} {'max err [cm]':>13} {'collisions':>11}"
    )
    for mode, log in zip(ASSISTANCE_MODES, logs, strict=True):
        print(
            f"{mode:<8} {str(log.success):>7} {log.duration:>9.2f} "
            f"{100 * log.tracking_errors.mean():>14.2f} {100 * log.tracking_errors.max():>13.2f} "
            f"{log.n_collisions:>11d}"
        )
    path = plot_trajectories(
        args.out / "trajectories.png", boxes, rails, names,
        [log.positions for log in logs], [f"{m} mode" for m in ASSISTANCE_MODES],
        goals=[goal], title=f"Straight push toward the '{task}' goal",
    )  # fmt: skip
    print(f"figure: {path}")
    if args.video is not None:
        fps = gym.make(ENV_ID).metadata["render_fps"]
        video = write_mp4(args.video, frames, fps)
        print(f"video: {video} ({', '.join(spans)}; {len(frames)} frames at {fps} fps)")
    return 0
