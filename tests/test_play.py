"""``pvf play`` and ``pvf compare``: the study design, its folder, a whole session with a
stand-in viewer (a scripted person drags the hand to the goal), resume, and the report.

The window itself is tested under Xvfb (``tests/test_gui.py``) and by the pilot
(``scripts/pilot_play.py``); here MuJoCo's viewer handle is replaced by
``tests/standin_viewer.py`` and pacing is switched off, so a 10 s trial takes a fraction
of a second.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
from standin_viewer import StandInHandle

from pvf_gym.benchmark.study import StudyFolder, participant_plan, williams_orders
from pvf_gym.cli import main
from pvf_gym.envs import viewer as viewer_module
from pvf_gym.guides.demos import load_demos

TASKS = ("upper", "lower")


# ------------------------------------------------------------------ design
@pytest.mark.parametrize("n", [2, 3, 4])
def test_williams_orders_balance_position_and_carry_over(n: int) -> None:
    modes = tuple("abcd"[:n])
    orders = williams_orders(modes)
    assert len(orders) == (n if n % 2 == 0 else 2 * n)
    assert all(sorted(o) == sorted(modes) for o in orders)
    for position in range(n):  # every mode at every position equally often
        counts = [sum(o[position] == m for o in orders) for m in modes]
        assert len(set(counts)) == 1
    pairs = [(o[i], o[i + 1]) for o in orders for i in range(n - 1)]
    counts = [pairs.count(p) for p in itertools.permutations(modes, 2)]
    assert len(set(counts)) == 1  # every mode follows every other equally often


def test_participant_plan_blocks_practice_and_shared_seeds() -> None:
    order0, plan0 = participant_plan("P1", 0, TASKS, ("none", "single", "multi"), 2, 1, 0, TASKS)
    order1, plan1 = participant_plan("P2", 1, TASKS, ("none", "single", "multi"), 2, 1, 0, TASKS)
    assert order0 != order1 and sorted(order0) == sorted(order1)
    assert [t.mode for t in plan0] == [m for m in order0 for _ in range(5)]
    assert [t.practice for t in plan0[:5]] == [True, False, False, False, False]
    recorded = [t for t in plan0 if not t.practice]
    assert len({t.key for t in recorded}) == len(recorded) == 12
    # Trial k of a task starts from the same pose in every mode and for every participant.
    seeds = {(t.task, t.episode): t.seed for t in recorded}
    assert all(seeds[(t.task, t.episode)] == t.seed for t in plan1 if not t.practice)
    assert {t.seed for t in plan0 if t.practice}.isdisjoint(seeds.values())


def test_study_folder_keeps_plans_and_refuses_other_settings(tmp_path: Path) -> None:
    settings = {"tasks": list(TASKS), "modes": ["none", "multi"], "trials": 2,
                "familiarisation": 0, "seed": 0, "env_kwargs": {}, "device": "mouse"}  # fmt: skip
    study = StudyFolder(tmp_path, settings)
    first = study.plan("P1", TASKS)
    again = StudyFolder(tmp_path, settings)
    assert again.plan("P1", TASKS) == first
    assert again.plan("P2", TASKS)[0].mode != first[0].mode
    design = json.loads((tmp_path / "design.json").read_text())
    assert design["participants"]["P2"]["index"] == 1 and design["tasks"] == list(TASKS)
    with pytest.raises(ValueError, match="trials = 2, not 3"):
        StudyFolder(tmp_path, {**settings, "trials": 3})
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "design.json").write_text('{"tasks": ["upper"], "modes": ["none"]}')
    with pytest.raises(ValueError, match="not the design of a pvf play study"):
        StudyFolder(tmp_path / "other", settings)


# ------------------------------------------------------------------ a whole session
class Person:
    """Plays the participant in the stand-in viewer: presses Space whenever a trial waits,
    and drags the hand to the upper goal (a straight drag) during trials."""

    def __init__(self, goal: np.ndarray, interrupt_after: int | None = None) -> None:
        self.goal = goal
        self.handles: list[StandInHandle] = []
        self.interrupt_after = interrupt_after
        self.rows_seen = 0

    def launch(self, model: Any, data: Any, **kwargs: Any) -> StandInHandle:
        handle = StandInHandle(model, data, **kwargs)
        handle.on_sync = self.act
        self.handles.append(handle)
        return handle

    def act(self, handle: StandInHandle) -> None:
        handle.press(viewer_module.KEY_SPACE)
        if handle.data.time > 0.1:  # in a trial: the hand is dragged to the goal
            pert = handle.perturb
            pert.active = int(viewer_module.mujoco.mjtPertBit.mjPERT_TRANSLATE)
            pert.refpos[:] = self.goal
        else:
            handle.perturb.active = 0


@pytest.fixture
def person(monkeypatch: pytest.MonkeyPatch) -> Person:
    """A stand-in viewer driven by :class:`Person`, no pacing, no waiting between trials."""
    import mujoco.viewer

    from pvf_gym.cli import play
    from pvf_gym.envs import cupboard

    goal = np.array([0.865, 0.0, 0.525])  # the upper goal
    p = Person(goal)
    monkeypatch.setattr(mujoco.viewer, "launch_passive", p.launch)
    monkeypatch.setattr(viewer_module, "check_display", lambda: None)
    monkeypatch.setattr(cupboard, "check_display", lambda: None)
    monkeypatch.setattr(viewer_module.PacedClock, "wait", lambda self, t: None)
    monkeypatch.setattr(play, "RESULT_SECONDS", 0.0)
    return p


def _play(out: Path, participant: str, *extra: str) -> int:
    return main(["play", "--participant", participant, "--tasks", "upper", "--modes",
                 "none,single", "--trials", "2", "--familiarisation", "1", "--countdown", "0",
                 "--out", str(out), *extra])  # fmt: skip


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "episodes.csv", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_a_session_writes_the_benchmark_files_and_resumes(
    person: Person, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    assert _play(out, "P01") == 0
    log = capsys.readouterr().out
    assert log.count("\nready ") + log.startswith("ready ") == 6  # 2 practice + 4 recorded
    assert len(person.handles) == 2  # one window per mode block, each closed
    assert all(not h.running for h in person.handles)
    rows = _rows(out)
    assert sorted((r["user"], r["mode"], r["episode"]) for r in rows) == [
        ("P01", m, e) for m in ("none", "single") for e in ("0", "1")
    ]
    single = [r for r in rows if r["mode"] == "single"]
    assert all(r["success"] == "1" and float(r["effort_Ns"]) > 0.0 for r in single)
    design = json.loads((out / "design.json").read_text())
    assert design["kind"] == "study" and design["participants"]["P01"]["mode_order"]
    trajectory = load_demos(out / "trajectories" / "P01" / "upper_single_00.npz")
    assert trajectory.tasks == ["upper"] and trajectory.meta["participant"] == "P01"
    end = trajectory.trajectories[0][-1]
    assert np.linalg.norm(end - person.goal) < 0.03
    with np.load(out / "trajectories" / "P01" / "upper_single_00.npz") as data:
        forces = data["operator_forces"]
    assert forces.shape == (len(trajectory.trajectories[0]), 3) and forces.max() > 1.0
    for name in ("table.md", "summary.json", "stats.json", "figure.png"):
        assert (out / name).is_file()
    # The same command again: nothing left to do, nothing added.
    assert _play(out, "P01") == 0
    assert len(_rows(out)) == 4 and "recorded=4 planned=4" in capsys.readouterr().out
    # A person's trials feed the guide tools: pvf guides add reads the trial files.
    lib = tmp_path / "people.npz"
    files = sorted(str(f) for f in (out / "trajectories" / "P01").glob("*_single_*.npz"))
    assert main(["guides", "add", *files, "--library", str(lib)]) == 0
    assert lib.is_file()


def test_a_crash_mid_session_loses_only_the_trial_in_flight(
    person: Person, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from pvf_gym.benchmark import results

    out = tmp_path / "study"
    appended = results.EpisodeFile.append

    def append_then_crash(self: Any, key: Any, row: Any) -> None:
        appended(self, key, row)
        raise KeyboardInterrupt  # the process dies right after the first recorded trial

    monkeypatch.setattr(results.EpisodeFile, "append", append_then_crash)
    assert _play(out, "P01") == 130
    assert len(_rows(out)) == 1
    monkeypatch.setattr(results.EpisodeFile, "append", appended)
    assert _play(out, "P01") == 0
    rows = _rows(out)
    assert len(rows) == 4 and len({(r["mode"], r["episode"]) for r in rows}) == 4


def test_keyboard_device_hears_the_viewers_keys(person: Person) -> None:
    """With the viewer open, a key press in the window moves the hand (and so pushes)."""
    import gymnasium as gym

    import pvf_gym
    from pvf_gym.envs.hand import KeyboardOperator

    env = gym.make(pvf_gym.ENV_ID, assistance="none", render_mode="human")
    obs, info = env.reset(seed=0)
    operator = KeyboardOperator(env, step=0.02)
    operator.reset(seed=0)
    handle = person.handles[-1]
    hand = env.unwrapped.scene.hand_position.copy()
    handle.press(viewer_module.KEY_PAGE_UP)
    handle.press(viewer_module.KEY_PAGE_UP)
    handle.press(viewer_module.KEY_SPACE)  # the study's start key: not a push
    action = operator(obs, info)
    np.testing.assert_allclose(env.unwrapped.scene.hand_position - hand, [0.0, 0.0, 0.04])
    assert action[2] > 0.0
    env.close()
    assert not handle.running


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--participant", "P 1"], "--participant 'P 1': use 1-32 letters"),
        (["--trials", "0"], "--trials must be >= 1, got 0"),
        (["--modes", "none,fast"], "unknown --modes ['fast']; valid: none, single, multi"),
        (["--tasks", "top"], "unknown --tasks ['top']; valid: upper, lower"),
        (["--env-kwarg", "render_mode=rgb_array"], "'render_mode' is set by the benchmark"),
    ],
)
def test_play_flag_errors_are_one_line_with_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], message: str
) -> None:
    args = {"--participant": "P1", "--out": str(tmp_path / "s")}
    for flag, value in zip(flags[::2], flags[1::2], strict=True):
        args[flag] = value
    with pytest.raises(SystemExit) as exc:
        main(["play", *itertools.chain.from_iterable(args.items())])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_play_without_a_display_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SystemExit) as exc:
        main(["play", "--participant", "P1", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "needs a display" in err and "xvfb-run" in err


# ------------------------------------------------------------------ compare
def _fake_run(folder: Path, users: list[str], time_s: float, kind: str) -> None:
    from pvf_gym.benchmark.measures import COLUMNS
    from pvf_gym.benchmark.results import format_row

    folder.mkdir(parents=True)
    rng = np.random.default_rng(len(users))
    lines = [",".join(COLUMNS) + "\n"]
    for user, mode, e in itertools.product(users, ("none", "multi"), range(3)):
        t = time_s + (0.0 if mode == "none" else -0.5) + 0.1 * rng.standard_normal()
        lines.append(format_row({"user": user, "task": "upper", "mode": mode, "episode": e,
                                 "seed": e, "time_s": float(t), "tracking_error_cm": 2.0,
                                 "max_error_cm": 4.0, "collided": mode == "none",
                                 "n_collisions": int(mode == "none"), "effort_Ns": 30.0 + e,
                                 "success": True, "recognition_s": 0.4 if mode == "multi" else None}))  # fmt: skip
    (folder / "episodes.csv").write_text("".join(lines))
    design = {"kind": kind, "tasks": ["upper"], "modes": ["none", "multi"], "trials": 3}
    (folder / "design.json").write_text(json.dumps(design))


def test_compare_puts_people_beside_synthetic_users(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fake_run(tmp_path / "people", ["P01"], 3.0, "study")
    _fake_run(tmp_path / "bench", ["user0", "user1"], 2.0, "benchmark")
    out = tmp_path / "cmp"
    assert (
        main(["compare", str(tmp_path / "people"), str(tmp_path / "bench"), "--out", str(out)]) == 0
    )
    combined = _rows(out)
    assert {r["user"] for r in combined} == {"people/P01", "bench/user0", "bench/user1"}
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["operators"]) == {"people", "bench"}
    people = summary["operators"]["people"]["groups"]["upper"]["none"]["time_s"]
    assert people["n"] == 3 and people["mean"] == pytest.approx(3.0, abs=0.2)
    text = (out / "compare.md").read_text()
    row = next(
        line for line in text.splitlines() if line.startswith("| execution time [s] | upper: none")
    )
    delta = float(row.rstrip(" |").split("|")[-1])
    assert delta == pytest.approx(-1.0, abs=0.25)  # the synthetic users were 1 s faster
    assert (out / "figure.png").is_file() and "operator group people" in (
        out / "table.md"
    ).read_text()
    # One folder: its own report, in place.
    assert main(["compare", str(tmp_path / "people")]) == 0
    assert (tmp_path / "people" / "table.md").is_file()


def test_compare_errors_name_the_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["compare", str(tmp_path / "missing")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and f"{tmp_path / 'missing' / 'episodes.csv'} does not exist" in err
    _fake_run(tmp_path / "a", ["P01"], 3.0, "study")
    with pytest.raises(SystemExit) as exc:
        main(["compare", str(tmp_path / "a"), str(tmp_path / "a"), "--labels", "x,x"])
    assert exc.value.code == 2 and "must be distinct" in capsys.readouterr().err
