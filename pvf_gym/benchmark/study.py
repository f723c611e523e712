"""A user study with real people: the design, the study folder, and what each trial leaves.

``pvf play`` (:mod:`pvf_gym.cli.play`) runs it; this module holds what does not need a
window, so it is tested without one.

**Design.** Each participant does every task in every mode, ``trials`` times, in blocks of
one mode each. The order of the blocks is counterbalanced across participants by a Williams
design (Williams 1949; :func:`williams_orders`): a balanced Latin square in which every mode
comes at every position equally often and follows every other mode equally often, so
learning and fatigue do not favour one mode. The k-th participant to join a study folder
gets order k modulo the number of orders (6 for three modes). Within a block the tasks'
trials come in an order shuffled per participant and block. Each block opens with
``familiarisation`` practice trials in its mode, shown as practice and not recorded.

**Seeds and pairing.** A trial's seed (the arm's start noise) is
:func:`~pvf_gym.benchmark.design.episode_seed` of the study seed, user index 0, the task's
index and the trial number: every participant and every mode start trial k of a task from
the same pose, so the benchmark's paired comparisons (same user, task and episode number
across modes) compare like with like, as they do for the synthetic users.

**The folder** (``--out``), the same files ``pvf benchmark`` writes, so its report and
statistics run on it unchanged:

* ``design.json``: the study's settings and, per participant, the index, the block order
  and the planned trials (:func:`participant_plan`), written before the first trial;
* ``episodes.csv``: one row per recorded trial, in the benchmark's columns with
  ``user`` = the participant ID and ``episode`` = the trial number, appended and flushed as
  each trial ends (:class:`~pvf_gym.benchmark.results.EpisodeFile`): a crash loses at
  most the trial in flight, and running the same command again continues;
* ``trajectories/<participant>/<task>_<mode>_<trial>.npz``: each recorded trial's wrist
  path at the operator rate as a one-demo set of :mod:`pvf_gym.guides.demos` (plus the
  forces, probabilities and tracking error as extra arrays), so
  ``pvf guides add trajectories/P01/*.npz --library LIB`` reads them;
* ``demos.npz``: every successful trial in mode "none" (a person moving the arm without
  guides, the kinesthetic teaching of the paper), with task labels, rewritten after each
  trial: ``pvf guides learn demos.npz`` learns guides from people.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.benchmark.design import DEFAULT_METHOD, check_choices, episode_seed, format_env_kwargs
from pvf_gym.benchmark.episode import EpisodeLog
from pvf_gym.control import ASSISTANCE_MODES
from pvf_gym.files import write_json_atomic
from pvf_gym.guides.demos import save_demos

STUDY_FORMAT_VERSION = 1
PARTICIPANT_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,31}")
"""Participant IDs: they name CSV rows and folders, so letters, digits, ``_`` and ``-``."""
STUDY_SETTINGS = ("tasks", "modes", "trials", "familiarisation", "seed", "env_kwargs", "device")
"""What every participant of one study folder shares (checked on every run)."""


def williams_orders(modes: Sequence[str]) -> list[tuple[str, ...]]:
    """The block orders of a Williams design for ``modes``: n orders for even n, 2n for odd.

    Row r of the standard construction is r, r+1, r−1, r+2, r−2, ... (mod n); for odd n,
    the reversed rows are added, since n rows alone cannot balance the carry-over.
    """
    n = len(modes)
    if n == 0:
        raise ValueError("no modes to order")
    base = [0]
    for k in range(1, n):
        base.append((k + 1) // 2 if k % 2 else n - k // 2)
    rows = [tuple(modes[(b + r) % n] for b in base) for r in range(n)]
    if n % 2:
        rows += [tuple(reversed(row)) for row in rows]
    return rows


@dataclass(frozen=True)
class Trial:
    """One trial of a participant's session, in the order they do it."""

    participant: str
    task: str
    mode: str
    episode: int
    seed: int
    order: int
    block: int
    practice: bool

    @property
    def key(self) -> tuple[str, str, str, int, str]:
        """(user, task, mode, episode, method), the row key of ``episodes.csv``.

        A study runs the env's default method, the paper's, in "multi" (and none elsewhere).
        """
        method = DEFAULT_METHOD if self.mode == "multi" else ""
        return (self.participant, self.task, self.mode, self.episode, method)


def participant_plan(
    participant: str,
    index: int,
    tasks: Sequence[str],
    modes: Sequence[str],
    trials: int,
    familiarisation: int,
    seed: int,
    all_tasks: Sequence[str],
) -> tuple[tuple[str, ...], list[Trial]]:
    """The block order and every trial, practice included, of the ``index``-th participant.

    Practice trials use episode numbers from ``trials`` on (their seeds differ from every
    recorded trial's) and cycle through the tasks.
    """
    if trials < 1:
        raise ValueError(f"--trials must be >= 1, got {trials}")
    if familiarisation < 0:
        raise ValueError(f"--familiarisation must be >= 0, got {familiarisation}")
    orders = williams_orders(modes)
    order = orders[index % len(orders)]
    plan: list[Trial] = []
    for block, mode in enumerate(order):
        for k in range(familiarisation):
            task = tasks[k % len(tasks)]
            e = trials + block * familiarisation + k
            s = episode_seed(seed, 0, list(all_tasks).index(task), e)
            plan.append(Trial(participant, task, mode, e, s, len(plan), block, True))
        cells = [(task, e) for task in tasks for e in range(trials)]
        shuffle = np.random.default_rng([seed, index, block]).permutation(len(cells))
        for j in shuffle:
            task, e = cells[j]
            s = episode_seed(seed, 0, list(all_tasks).index(task), e)
            plan.append(Trial(participant, task, mode, e, s, len(plan), block, False))
    return order, plan


def check_participant(participant: str) -> str:
    """The ID if it is a valid participant ID, else a ValueError saying what is valid."""
    if not PARTICIPANT_ID.fullmatch(participant):
        raise ValueError(
            f"--participant {participant!r}: use 1-32 letters, digits, '_' or '-' "
            "(it names rows of episodes.csv and a folder), starting with a letter or digit"
        )
    return participant


class StudyFolder:
    """A study's ``design.json``, read or started, and the participant plans in it.

    Every run of ``pvf play`` on the folder must use the study's settings
    (:data:`STUDY_SETTINGS`); a participant seen before keeps their plan, a new one gets
    the next index and with it the next block order.
    """

    def __init__(self, out: Path, settings: Mapping[str, Any]) -> None:
        self.out = out
        self.path = out / "design.json"
        self.settings = {k: settings[k] for k in STUDY_SETTINGS}
        check_choices(tuple(self.settings["modes"]), ASSISTANCE_MODES, "--modes")
        self.design: dict[str, Any] = self._read()

    def _read(self) -> dict[str, Any]:
        if not self.path.exists():
            return {"format_version": STUDY_FORMAT_VERSION, "kind": "study",
                    **self.settings, "counterbalancing": "Williams design over the mode blocks",
                    "participants": {}}  # fmt: skip
        try:
            design = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{self.path} is not a readable design.json ({exc})") from exc
        if not isinstance(design, dict) or design.get("kind") != "study":
            raise ValueError(
                f"{self.path} is not the design of a pvf play study (a benchmark folder?); "
                "use another --out folder"
            )
        if design.get("format_version") != STUDY_FORMAT_VERSION:
            raise ValueError(
                f"{self.path}: format_version {design.get('format_version')!r}, "
                f"this version reads {STUDY_FORMAT_VERSION}"
            )
        for key in STUDY_SETTINGS:
            before, now = design.get(key), self.settings[key]
            if json.dumps(before, sort_keys=True) != json.dumps(now, sort_keys=True):
                shown = (
                    (format_env_kwargs(before or {}), format_env_kwargs(now))
                    if key == "env_kwargs"
                    else (before, now)
                )
                raise ValueError(
                    f"{self.out} is a study with {key} = {shown[0]}, not {shown[1]}; "
                    "every participant of a study uses the same settings (use another --out "
                    "folder for another design)"
                )
        return design

    @property
    def participants(self) -> dict[str, Any]:
        """Participant ID → their entry (index, block order, planned trials)."""
        return self.design["participants"]

    def plan(self, participant: str, all_tasks: Sequence[str]) -> list[Trial]:
        """The participant's trials: as planned before, or planned now and written down."""
        entry = self.participants.get(participant)
        if entry is not None:
            return [Trial(participant=participant, **t) for t in entry["trials_planned"]]
        s = self.settings
        index = len(self.participants)
        order, plan = participant_plan(
            participant, index, s["tasks"], s["modes"], s["trials"], s["familiarisation"],
            s["seed"], all_tasks,
        )  # fmt: skip
        self.participants[participant] = {
            "index": index,
            "mode_order": list(order),
            "trials_planned": [
                {k: v for k, v in asdict(t).items() if k != "participant"} for t in plan
            ],
        }
        self.write()
        return plan

    def write(self) -> None:
        """Write ``design.json`` atomically."""
        self.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.path, self.design)


def trajectory_path(out: Path, trial: Trial) -> Path:
    """Where a recorded trial's wrist path goes."""
    return (
        out
        / "trajectories"
        / trial.participant
        / f"{trial.task}_{trial.mode}_{trial.episode:02d}.npz"
    )


def save_trajectory(path: Path, trial: Trial, log: EpisodeLog, row: Mapping[str, Any]) -> Path:
    """Write one trial as a one-demo set (readable by ``load_demos``) plus its signals."""
    meta = {"participant": trial.participant, "task": trial.task, "mode": trial.mode,
            "trial": trial.episode, "seed": trial.seed, "block": trial.block,
            "guide_names": log.guide_names, "success": bool(row["success"]),
            "time_s": float(row["time_s"])}  # fmt: skip
    extra = {
        "operator_forces": log.operator_forces, "assistance_forces": log.assistance_forces,
        "probabilities": log.probabilities, "tracking_errors": log.tracking_errors,
        "lyapunov": log.lyapunov,
    }  # fmt: skip
    return save_demos(path, [log.positions], log.dt, tasks=[trial.task], meta=meta, extra=extra)


def collect_demos(out: Path, mode: str = "none") -> Path | None:
    """Rewrite ``out/demos.npz`` from the successful trials in ``mode``; None if there are none.

    Read back from the trial files rather than kept in memory, so the file also holds the
    trials of earlier sessions and of every participant.
    """
    from pvf_gym.guides.demos import load_demos

    demos, tasks, sources = [], [], []
    dt = 0.0
    for path in sorted((out / "trajectories").glob("*/*.npz")):
        demo = load_demos(path)
        if demo.meta.get("mode") == mode and demo.meta.get("success"):
            demos.append(demo.trajectories[0])
            tasks.append(str(demo.meta["task"]))
            sources.append(str(path.relative_to(out)))
            dt = demo.dt
    if not demos:
        return None
    meta = {"source": "pvf play", "mode": mode, "files": sources}
    return save_demos(out / "demos.npz", demos, dt, tasks=tasks, meta=meta)


def describe(settings: Mapping[str, Any]) -> str:
    """One line naming a study's design, for the report's title."""
    return (
        f"pvf play: {len(settings['tasks'])} tasks × {len(settings['modes'])} modes × "
        f"{settings['trials']} trials per participant"
    )


__all__ = [
    "PARTICIPANT_ID",
    "STUDY_FORMAT_VERSION",
    "StudyFolder",
    "Trial",
    "check_participant",
    "collect_demos",
    "describe",
    "participant_plan",
    "save_trajectory",
    "trajectory_path",
    "williams_orders",
]
