"""The ``pvf`` command: thin entry points over the library (parsing, progress, files)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

# Rendering (``pvf demo --video``) needs an OpenGL backend chosen before mujoco is imported:
# without a display MuJoCo's default, GLFW, cannot make a context, and EGL can.
if not any(os.environ.get(v) for v in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")):
    os.environ["MUJOCO_GL"] = "egl"

from pvf_gym import __version__  # noqa: E402
from pvf_gym.cli import benchmark, demo, demos, guides, operators, scene, sweep, train, train_method  # noqa: E402
from pvf_gym.cli.help_text import show_defaults  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    """The ``pvf`` parser with one subcommand per job."""
    parser = argparse.ArgumentParser(
        prog="pvf", description="Parallel guiding virtual fixtures: simulation benchmark."
    )
    parser.add_argument("--version", action="version", version=f"pvf {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    benchmark.add_parser(sub)
    demo.add_parser(sub)
    demos.add_parser(sub)
    guides.add_parser(sub)
    operators.add_parser(sub)
    scene.add_parser(sub)
    sweep.add_parser(sub)
    train.add_parser(sub)
    train_method.add_parser(sub)
    from pvf_gym.cli import compare, play, stability

    compare.add_parser(sub)
    play.add_parser(sub)
    stability.add_parser(sub)
    show_defaults(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The ``pvf`` command (the console script calls it through :mod:`pvf_gym.console`)."""
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)
