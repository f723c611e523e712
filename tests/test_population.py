"""The scripted population: each style does what it claims, the ranges file, the calibration."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.human import (
    NUMERIC_FIELDS,
    STYLES,
    HumanParams,
    ScriptedHuman,
    builtin_spec,
    default_population_spec,
    draw_population,
    load_population_spec,
    make_population,
    save_population_spec,
)
from agents.planning import SubMovementPath
from pvf_gym.benchmark import EpisodeLog, run_episode

ROOT = Path(__file__).resolve().parents[1]


def _person(style: str, **changes: float) -> HumanParams:
    """A mid-range person of ``style`` from the built-in spec."""
    spec = builtin_spec()
    values = {k: float(np.mean(spec.range_of(style, k))) for k in NUMERIC_FIELDS}
    values.update(changes)
    return HumanParams(style=style, **values)


def _run(style: str, mode: str, task: str = "upper", seed: int = 0) -> EpisodeLog:
    env = gym.make(pvf_gym.ENV_ID, assistance=mode)
    return run_episode(env, ScriptedHuman(_person(style)), seed=seed, task=task)


def _path_ratio(positions: np.ndarray) -> float:
    """Path length over the start-to-end distance: 1 for a straight line."""
    length = np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()
    return float(length / np.linalg.norm(positions[-1] - positions[0]))


@pytest.mark.parametrize("style", STYLES)
def test_each_style_gives_a_valid_finite_action_stream(style: str) -> None:
    log = _run(style, "single", task="lower")
    actions = log.operator_forces[1:]
    assert np.all(np.isfinite(actions)) and len(actions) > 10
    assert np.abs(actions).max() <= pvf_gym.conventions.DEFAULT_MAX_FORCE + 1e-6
    assert not log.physics_error


def test_straight_style_reaches_straighter_than_planned() -> None:
    def plan_ratio(style: str) -> float:
        user = ScriptedHuman(_person(style))
        user.reset(seed=0)
        start, goal = np.zeros(3), np.array([0.5, 0.2, 0.1])
        plan = user._new_plan(start, goal, start_time=0.0)
        ts = np.linspace(0.0, plan.end_time, 200)
        return _path_ratio(np.array([plan.at(t)[0] for t in ts]))

    assert plan_ratio("straight") < 1.01 < plan_ratio("planned")
    assert plan_ratio("detour") > plan_ratio("planned")


def test_detour_strays_farther_from_the_guide_than_planned_unassisted() -> None:
    err = {s: np.mean(_run(s, "none").tracking_errors[1:]) for s in ("planned", "detour")}
    assert err["detour"] > err["planned"] + 0.003, err


def test_forceful_users_push_harder_than_the_guide_and_anyone_else() -> None:
    forceful, planned = _run("forceful", "single"), _run("planned", "single")
    f_op = np.linalg.norm(forceful.operator_forces, axis=1).max()
    assert f_op > np.linalg.norm(forceful.assistance_forces, axis=1).max()
    assert f_op > 35.0 > np.linalg.norm(planned.operator_forces, axis=1).max()


def test_stop_and_go_pauses_between_strokes() -> None:
    user = ScriptedHuman(_person("stop_and_go"))
    user.reset(seed=0)
    plan = user._new_plan(np.zeros(3), np.array([0.5, 0.2, 0.1]), start_time=0.0)
    assert isinstance(plan, SubMovementPath) and len(plan.pauses) >= 1
    ts = np.arange(0.0, plan.end_time, 0.01)
    speeds = np.array([np.linalg.norm(plan.at(t)[1]) for t in ts])
    moving = speeds > 1e-3
    # The plan comes to rest inside the motion, once per pause.
    starts = np.flatnonzero(np.diff(moving.astype(int)) == 1)
    assert len(starts) == len(plan.pauses) + 1  # the start, then once after each pause
    np.testing.assert_allclose(plan.at(plan.end_time)[0], plan.point(1.0)[0], atol=1e-9)
    # And in the env the hand actually comes nearly to rest mid-way: a slow dip.
    log = _run("stop_and_go", "none", task="lower")
    v = np.linalg.norm(np.diff(log.positions, axis=0), axis=1) / log.dt
    peak = int(np.argmax(v))
    assert v[peak:].min() < 0.3 * v[peak] or v[:peak].min() < 0.3 * v[peak]


def test_mind_changer_style_heads_for_the_other_shelf_first() -> None:
    log = _run("mind_changer", "none", task="lower")
    p_lower = log.probabilities[:, log.guide_names.index("lower")]
    assert p_lower[: len(p_lower) // 3].min() < 0.5


def test_signal_dependent_noise_grows_with_the_command() -> None:
    user = ScriptedHuman(_person("planned", signal_noise=0.1))
    user.reset(seed=0)
    small = np.std([user._signal_noise(np.array([1.0, 0, 0])) for _ in range(2000)])
    big = np.std([user._signal_noise(np.array([20.0, 0, 0])) for _ in range(2000)])
    assert big / small == pytest.approx(20.0, rel=0.1)


def test_population_draws_styles_by_their_shares() -> None:
    styles = [u.style for u in draw_population(400, 0, builtin_spec())]
    for style, share in builtin_spec().style_probabilities.items():
        assert styles.count(style) / 400 == pytest.approx(share, abs=0.06)
    forceful = [u for u in draw_population(200, 0, builtin_spec()) if u.style == "forceful"]
    assert min(u.params.force_limit for u in forceful) >= 45.0


def test_ranges_file_round_trips(tmp_path: Path) -> None:
    spec = builtin_spec()
    path = save_population_spec(spec, tmp_path / "pop.json")
    back = load_population_spec(path)
    assert back.ranges == spec.ranges and back.style_ranges == spec.style_ranges
    assert back.style_probabilities == spec.style_probabilities
    assert back.source == str(path)
    assert [u.params for u in draw_population(5, 3, back)] == [
        u.params for u in draw_population(5, 3, spec)
    ]


@pytest.mark.parametrize(
    "breakage",
    [
        lambda d: d.pop("ranges"),
        lambda d: d.update(format_version=99),
        lambda d: d["ranges"].update(speed=[0.4, 0.2]),
        lambda d: d["ranges"].pop("stiffness"),
        lambda d: d["style_probabilities"].update(planned=5.0),
        lambda d: d["style_probabilities"].update(flying=0.0),
    ],
)
def test_a_bad_ranges_file_raises_naming_it(tmp_path: Path, breakage) -> None:  # noqa: ANN001
    raw = builtin_spec().to_json()
    breakage(raw)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ValueError, match="broken.json"):
        load_population_spec(path)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="broken.json"):
        load_population_spec(path)


def test_make_population_uses_the_shipped_file() -> None:
    spec = default_population_spec()
    assert spec.source.endswith("population.json") and spec.calibration["command"]
    assert [u.params for u in make_population(3, 2)] == [
        u.params for u in draw_population(3, 2, spec)
    ]


def test_calibration_script_runs_on_a_tiny_budget(tmp_path: Path) -> None:
    out = tmp_path / "pop.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "calibrate_population.py")]
    cmd += ["--budget", "2", "--episodes", "1", "--users", "1", "--workers", "1"]
    proc = subprocess.run(
        [*cmd, "--kind", "scripted", "--out", str(out)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    assert "target" in proc.stdout and "upper" in proc.stdout and "lower" in proc.stdout
    spec = load_population_spec(out)
    assert spec.calibration["evaluations"] == 2
    assert set(spec.calibration["targets"].values()) == {2.7, 3.3, 3.0, 5.2}
    assert len(draw_population(2, 0, spec)) == 2
    # The people's calibration adds its section and keeps the scripted one.
    proc = subprocess.run(
        [*cmd, "--kind", "people", "--demos-per-task", "1", "--out", str(out)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    assert "predicted" in proc.stdout and "cells missing" in proc.stdout
    people = json.loads(out.read_text())["people"]
    assert people["calibration"]["evaluations"] == 2
    assert "re-taught at every evaluation" in people["calibration"]["guides"]
    # only the fitted ranges: every other one has one owner, agents.person.DRAW_RANGES
    assert set(people["ranges"]) == {"speed", "route_scatter", "route_bow"}
    assert {(r["mode"], r["measure"]) for r in people["predictions"]} == {
        (m, k) for m in ("none", "single", "multi") for k in ("time_s", "tracking_error_cm")
    }
    assert load_population_spec(out).calibration == spec.calibration
