"""``pvf play``: a person moves the robot in the viewer, trial by trial: a small user study.

For each participant: blocks of one assistance mode each, in a counterbalanced order; each
block opens with practice trials; before each trial the window shows the task and waits
for Space (or Enter), then counts down 3-2-1 and the trial runs, in real time, until the
object is placed or 10 s are up. Every recorded trial is appended to ``episodes.csv`` in
the benchmark's format with its wrist path beside it (the design and the files are in
:mod:`pvf_gym.benchmark.study`). Closing the window or Ctrl-C stops the session; the
same command continues where it stopped.

The person drags the yellow hand with the mouse (``--device mouse``, the default) or
pushes it with the arrow keys and Page Up/Down (``--device keyboard``). Each step of the
session is also one line on stdout (``ready``, ``go``, ``done`` with key=value fields), an
experimenter's log that a script can follow (``scripts/pilot_play.py`` does, to drive a
pilot with a scripted mouse).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from pvf_gym.cli.errors import usage_error
from pvf_gym.control import ASSISTANCE_MODES

DEVICES = ("mouse", "keyboard")
MODE_TEXT = {"none": "none", "single": "the task's", "multi": "all"}
"""The overlay's ``guides`` line per mode block. Status values stay short (at most
``STATUS_WIDTH`` characters): the panel widens with its longest line, and at 853 px a
longer one ran under the centred prompt ("2/3: the task's guide" was clipped)."""
STATUS_WIDTH = 10
RESULT_SECONDS = 1.5


def add_parser(sub: Any) -> None:
    """Register the ``play`` subcommand."""
    p = sub.add_parser(
        "play",
        help="a person moves the robot in the viewer: a user study, same files as pvf benchmark",
        description="A person moves the robot in the viewer, trial by trial: a small user "
        "study whose folder holds the same files as a pvf benchmark run.",
    )
    p.add_argument("--participant", required=True, metavar="ID",
                   help="participant ID (letters, digits, _ and -): the user column of episodes.csv")  # fmt: skip
    p.add_argument("--tasks", default=None, metavar="A,B",
                   help="comma-separated tasks (default: all the env's tasks, its guides' names)")  # fmt: skip
    p.add_argument("--modes", default=",".join(ASSISTANCE_MODES), metavar="M,M",
                   help=f"assistance modes, one block each (default {','.join(ASSISTANCE_MODES)})")  # fmt: skip
    p.add_argument("--trials", type=int, default=5,
                   help="recorded trials per task and mode (default 5)")  # fmt: skip
    p.add_argument("--familiarisation", type=int, default=1, metavar="N",
                   help="practice trials at the start of each mode block, not recorded (default 1)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="study folder: design.json, episodes.csv, trajectories/; rerun to resume")  # fmt: skip
    p.add_argument("--device", choices=DEVICES, default="mouse",
                   help="mouse: drag the hand (default); keyboard: arrows and Page Up/Down push it")  # fmt: skip
    p.add_argument("--countdown", type=float, default=3.0,
                   help="seconds counted down before each trial (default 3)")  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=0, help="study seed: start poses, trial order (default 0)"
    )
    p.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                   help="a CupboardEnv keyword for every trial, as in pvf benchmark; repeatable")  # fmt: skip
    p.add_argument("--no-shadows", action="store_true",
                   help="draw without shadows (faster under a software renderer such as Xvfb)")  # fmt: skip
    p.set_defaults(func=run)


def _usage_error(message: str) -> NoReturn:
    """A user error of this command (see :func:`pvf_gym.cli.errors.usage_error`)."""
    usage_error("pvf play", message)


def log(event: str, **fields: Any) -> None:
    """One line of the session log on stdout: the event and its key=value fields."""
    print(" ".join([event, *(f"{k}={v}" for k, v in fields.items())]), flush=True)


class ViewerClosed(Exception):
    """The person closed the window: the session stops and the trial in flight is dropped."""


class _WhileOpen:
    """An operator that stops the episode (by raising) once the window is closed."""

    def __init__(self, operator: Any, viewer: Any) -> None:
        self.operator, self.viewer = operator, viewer

    def reset(self, seed: int | None = None) -> None:
        self.operator.reset(seed=seed)

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        if not self.viewer.is_running:
            raise ViewerClosed
        return self.operator(obs, info)


def run(args: argparse.Namespace) -> int:
    """Check everything, then run the participant's remaining trials."""
    from pvf_gym.benchmark.design import check_choices
    from pvf_gym.benchmark.runner import check_env
    from pvf_gym.benchmark.study import StudyFolder, check_participant
    from pvf_gym.cli.benchmark import parse_env_kwargs
    from pvf_gym.envs.viewer import NoDisplayError, check_display

    try:
        participant = check_participant(args.participant)
        for flag, value, low in (("--trials", args.trials, 1),
                                 ("--familiarisation", args.familiarisation, 0)):  # fmt: skip
            if value < low:
                raise ValueError(f"{flag} must be >= {low}, got {value}")
        if not (np.isfinite(args.countdown) and args.countdown >= 0.0):
            raise ValueError(f"--countdown must be a number of seconds >= 0, got {args.countdown}")
        modes = check_choices(
            tuple(m.strip() for m in args.modes.split(",") if m.strip()),
            ASSISTANCE_MODES,
            "--modes",
        )
        env_kwargs = parse_env_kwargs(args.env_kwarg)
        env_tasks = check_env(env_kwargs, modes[0])
        tasks = (
            env_tasks
            if args.tasks is None
            else check_choices(
                tuple(t.strip() for t in args.tasks.split(",") if t.strip()), env_tasks, "--tasks"
            )
        )
        settings = {"tasks": list(tasks), "modes": list(modes), "trials": args.trials,
                    "familiarisation": args.familiarisation, "seed": args.seed,
                    "env_kwargs": env_kwargs, "device": args.device}  # fmt: skip
        study = StudyFolder(args.out, settings)
        check_display()
    except (ValueError, NoDisplayError) as exc:
        _usage_error(str(exc))
    plan = study.plan(participant, env_tasks)
    try:
        return session(args, study, plan, env_kwargs)
    except KeyboardInterrupt:
        print(f"stopped: {args.out / 'episodes.csv'} keeps the finished trials; rerun to resume")
        return 130


def session(
    args: argparse.Namespace, study: Any, plan: list[Any], env_kwargs: dict[str, Any]
) -> int:
    """Run the trials of ``plan`` not yet recorded, block by block, one window per block."""
    import gymnasium as gym

    from pvf_gym import ENV_ID
    from pvf_gym.benchmark.outputs import write_outputs
    from pvf_gym.benchmark.results import EpisodeFile
    from pvf_gym.benchmark.study import collect_demos, describe

    out: Path = args.out
    results = EpisodeFile(out / "episodes.csv")
    done = results.done()
    blocks = sorted({t.block for t in plan})
    recorded = [t for t in plan if not t.practice]
    todo = [t for t in recorded if t.key not in done]
    log("session", participant=plan[0].participant, recorded=len(recorded) - len(todo),
        planned=len(recorded), out=out)  # fmt: skip
    try:
        for block in blocks:
            trials = [t for t in plan if t.block == block]
            left = [t for t in trials if not t.practice and t.key not in done]
            if not left:
                continue
            # Practice only in a block not started yet: a resumed block goes on where it was.
            started = any(not t.practice and t.key in done for t in trials)
            run_now = [t for t in trials if (t.practice and not started) or t in left]
            mode = trials[0].mode
            env = gym.make(ENV_ID, assistance=mode, render_mode="human", **env_kwargs)
            try:
                if not run_block(args, env, run_now, block, len(blocks), results):
                    print(f"stopped (window closed): {out / 'episodes.csv'} keeps the finished "
                          "trials; rerun the same command to resume")  # fmt: skip
                    return 130
            finally:
                env.close()
    finally:
        results.close()
    collect_demos(out)
    print(write_outputs(out, args.seed, describe(study.settings), verbose=False))
    print(f"statistics (paired comparisons, mixed models) in {out / 'table.md'}; "
          "figure.png, summary.json, episodes.csv, trajectories/ beside it")  # fmt: skip
    log("finished", participant=plan[0].participant, out=out)
    return 0


def make_operator(device: str, env: Any) -> Any:
    """The person's device as an operator of ``env``."""
    from pvf_gym.envs.hand import HandOperator, KeyboardOperator

    return KeyboardOperator(env) if device == "keyboard" else HandOperator(env)


def run_block(args: argparse.Namespace, env: Any, trials: list[Any], block: int, n_blocks: int,
              results: Any) -> bool:  # fmt: skip
    """One mode block in one window; False if the person closed it."""
    from pvf_gym.benchmark.episode import run_episode
    from pvf_gym.benchmark.measures import episode_measures
    from pvf_gym.benchmark.study import save_trajectory, trajectory_path
    from pvf_gym.envs.viewer import KEY_ENTER, KEY_KP_ENTER, KEY_SPACE, keys_pressed

    u = env.unwrapped
    n_recorded = sum(not t.practice for t in trials)
    k_recorded = 0
    for trial in trials:
        # Reset first, so the window shows the start pose while the person reads the task;
        # run_episode resets again with the same seed, to the same state.
        env.reset(seed=trial.seed, options={"task": trial.task})
        viewer = u.viewer
        if args.no_shadows:
            viewer.shadows = False
        viewer.reset_camera()
        if not trial.practice:
            k_recorded += 1
        viewer.extra_status = [
            ("block", f"{block + 1}/{n_blocks}"),
            ("guides", MODE_TEXT[trial.mode]),
            ("trial", "practice" if trial.practice else f"{k_recorded}/{n_recorded}"),
        ]
        head = f"Put the box on the {trial.task} shelf"
        viewer.message = f"{head}\nPress Space to start"
        fields = {"participant": trial.participant, "block": f"{block + 1}/{n_blocks}",
                  "mode": trial.mode, "task": trial.task, "episode": trial.episode,
                  "practice": int(trial.practice), "seed": trial.seed}  # fmt: skip
        log("ready", **fields)
        start = keys_pressed(viewer, (KEY_SPACE, KEY_ENTER, KEY_KP_ENTER))
        while viewer.is_running and not viewer.idle(3600.0, start):
            pass
        if not viewer.is_running:
            return False
        counts = int(np.ceil(args.countdown))
        for n in range(counts, 0, -1):
            viewer.message = f"{head}\n{n}"
            viewer.idle(args.countdown / counts)
        viewer.message = f"{head}\nGo!"
        viewer.refresh_text()
        log("go", **fields)
        operator = _WhileOpen(make_operator(args.device, env), viewer)
        begun = time.perf_counter()
        try:
            episode = run_episode(env, operator, seed=trial.seed, task=trial.task)
        except ViewerClosed:
            return False
        wall = time.perf_counter() - begun
        row = {"user": trial.participant, "task": trial.task, "mode": trial.mode,
               "episode": trial.episode, "seed": trial.seed,
               **episode_measures(episode, trial.mode)}  # fmt: skip
        if not trial.practice:
            save_trajectory(trajectory_path(args.out, trial), trial, episode, row)
            results.append(trial.key, row)
        verdict = "placed" if row["success"] else "not placed"
        viewer.message = f"{head}\n{verdict} in {row['time_s']:.1f} s"
        log("done", **fields, success=int(row["success"]), time_s=f"{row['time_s']:.2f}",
            tracking_error_cm=f"{row['tracking_error_cm']:.2f}", collided=int(row["collided"]),
            realtime_factor=f"{row['time_s'] / wall:.3f}")  # fmt: skip
        viewer.idle(RESULT_SECONDS)
    return True
