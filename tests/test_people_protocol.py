"""The people follow the paper's protocol and never read the guides; their routes always exist.

* Guides swapped for others (bent 4 cm mid-route, ends kept) in "none": every action, time,
  success, collision and effort of a person is the same; only the tracking error, which is
  measured against the guides, may change.
* The fallback route never repeats a via point (a goal outside every compartment has
  itself as its approach point), and a route the planner cannot make is one ValueError that
  names the task, the goal and the scene.
* ``--change-of-mind P`` is every person's parameter, recorded in design.json; a bad P is one
  line with exit status 2; the shipped population changes nobody's mind.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.person import (
    MIN_VIA_GAP,
    Person,
    PersonParams,
    distinct_points,
    make_people,
    make_person,
    population_member,
)
from agents.planning import PlannedPath
from agents.scene_map import SceneMap
from pvf_gym.benchmark import run_episode
from pvf_gym.guides import SplineGuides

ROOT = Path(__file__).resolve().parents[1]


def bent_via_points(env: Any, bend: float = 0.04) -> list[np.ndarray]:
    """Via points along each of the env's guide means, the middle one moved ``bend`` m."""
    via = []
    for rail in env.unwrapped.rails:
        pts = rail[:: max(1, len(rail) // 8)].copy()
        pts[-1] = rail[-1]
        pts[len(pts) // 2] += np.array([-bend, 0.0, 0.0])
        via.append(pts)
    return via


def bent_library(env: Any, bend: float = 0.04) -> SplineGuides:
    """The env's guides as splines through their means, bent ``bend`` m sideways mid-route."""
    via = bent_via_points(env, bend)
    return SplineGuides(via, [0.02] * len(via), list(env.unwrapped.tasks))


def test_people_act_the_same_in_none_whatever_the_guides() -> None:
    shipped = gym.make(pvf_gym.ENV_ID, assistance="none")
    other = gym.make(pvf_gym.ENV_ID, assistance="none", guides=bent_library(shipped))
    assert not np.allclose(shipped.unwrapped.rails, other.unwrapped.rails, atol=0.02)
    for person in make_people(2, seed=3):
        for task in shipped.unwrapped.tasks:
            logs = []
            for env in (shipped, other):
                person.bind(env)
                logs.append(run_episode(env, person, seed=11, task=task))
            a, b = logs
            assert np.array_equal(a.operator_forces, b.operator_forces), (person.name, task)
            assert (a.success, a.n_collisions, len(a.operator_forces)) == (
                b.success, b.n_collisions, len(b.operator_forces)
            )  # fmt: skip
            assert not np.array_equal(a.tracking_errors, b.tracking_errors)


def test_distinct_points_by_hand() -> None:
    p = np.array([[0, 0, 0], [0, 0, 0.0005], [0.1, 0, 0], [0.1, 0, 0], [0.1004, 0, 0]], float)
    got = distinct_points(p)
    # the near repeat of the start goes; the last point replaces the one it nearly repeats
    assert np.array_equal(got, np.array([[0, 0, 0], [0.1004, 0, 0]], float))
    assert np.array_equal(distinct_points(p[:3]), p[[0, 2]])


def open_board_map() -> SceneMap:
    """A user's scene: one open board (no compartment), the goal 5 cm above it."""
    c = np.array([[0.8, 0.0, 0.2]])
    h = np.array([[0.15, 0.3, 0.01]])
    r = np.eye(3)[None]
    return SceneMap(c, r, h, np.zeros(3), (c - h).min(axis=0), (c + h).max(axis=0))


def test_the_fallback_route_to_an_open_board_repeats_no_point(monkeypatch: Any) -> None:
    scene = open_board_map()
    goal = np.array([0.8, 0.0, 0.26])
    assert np.array_equal(scene.exit_point(goal), goal)  # its own approach point
    person = Person(PersonParams(route_scatter=0.01))
    person.scene_map = scene
    monkeypatch.setattr(SceneMap, "route_clear", lambda self, points: False)  # every draw fails
    route = person.via_points(np.array([0.5, -0.4, 0.35]), goal)
    gaps = np.linalg.norm(np.diff(route, axis=0), axis=1)
    assert gaps.min() >= MIN_VIA_GAP and np.array_equal(route[-1], goal)
    PlannedPath(route, 2.0)  # scipy refused the repeated goal before


def test_a_route_that_cannot_be_planned_names_task_goal_and_scene(monkeypatch: Any) -> None:
    env = gym.make(pvf_gym.ENV_ID, assistance="none")
    person = make_person(seed=1, env=env)
    here = np.asarray(env.reset(seed=0)[0][0:3], dtype=np.float64)
    monkeypatch.setattr(person, "via_points", lambda start, goal, rng=None: np.array([here, here]))
    with pytest.raises(ValueError) as err:
        run_episode(env, person, seed=0, task="upper")
    text = str(err.value)
    assert "route to 'upper'" in text and "cupboard.xml" in text and "coincide" in text
    assert "\n" not in text


def test_the_shipped_population_changes_nobodys_mind_unless_asked() -> None:
    people = [population_member(i) for i in range(4)]
    assert all(p.params.change_of_mind == 0.0 for p in people)
    asked = population_member(2, change_of_mind=0.3)
    assert asked.params.change_of_mind == 0.3
    assert (
        asked.params.__class__(**{**vars(asked.params), "change_of_mind": 0.0}) == people[2].params
    )
    assert np.array_equal(asked.habit, people[2].habit)
    with pytest.raises(ValueError, match="change_of_mind"):
        population_member(0, change_of_mind=1.5)


def pvf(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(Path(sys.executable).with_name("pvf")), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)  # fmt: skip


def test_change_of_mind_is_a_design_factor_in_design_json(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = pvf("benchmark", "--operators", "population", "--users", "1", "--episodes", "1",
               "--modes", "none", "--change-of-mind", "0.5", "--no-progress", "--out", str(out),
               cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    design = json.loads((out / "design.json").read_text())
    text = json.dumps(design)
    assert '"change_of_mind": 0.5' in text
    bad = pvf("benchmark", "--operators", "population", "--change-of-mind", "2",
              "--out", str(tmp_path / "bad"), cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2
    assert bad.stderr.strip().count("\n") == 0 and "--change-of-mind" in bad.stderr
    assert not (tmp_path / "bad").exists()


def test_parameters_are_drawn_by_name_in_any_order(monkeypatch: Any) -> None:
    """Each parameter is its own stream's draw, so neither the order of the fields nor a
    parameter added to the model changes the others of a person."""
    from agents import person as module

    first = module.draw_params(np.random.default_rng(9), None, module.DRAW_RANGES)
    root = int(np.random.default_rng(9).integers(2**63))
    for name in module.PARAM_NAMES:
        lo, hi = module.DRAW_RANGES[name]
        assert getattr(first, name) == module.param_stream(root, name).uniform(lo, hi)
    monkeypatch.setattr(module, "PARAM_NAMES", tuple(reversed(module.PARAM_NAMES)))
    assert module.draw_params(np.random.default_rng(9), None, module.DRAW_RANGES) == first


def test_calibration_against_another_library_changes_only_the_errors(tmp_path: Path) -> None:
    """``calibrate_population.py --guides``: people ignore the guides in "none", so the
    unassisted times are the same; the errors are measured against the library given."""
    shipped = gym.make(pvf_gym.ENV_ID, assistance="none")
    bent = tmp_path / "bent.json"
    guides = [{"name": name, "via_points": pts.tolist(), "tube_std": 0.02}
              for name, pts in zip(shipped.unwrapped.tasks, bent_via_points(shipped, 0.06),
                                   strict=True)]  # fmt: skip
    bent.write_text(json.dumps({"format_version": 1, "units": "m", "kind": "spline",
                                "guides": guides}))  # fmt: skip
    script = [sys.executable, str(ROOT / "scripts" / "calibrate_population.py"), "--predict-only",
              "--users", "1", "--episodes", "1", "--workers", "1"]  # fmt: skip
    cells = {}
    for name, extra in (("shipped", []), ("bent", ["--guides", str(bent)])):
        out = tmp_path / f"{name}.json"
        subprocess.run([*script, *extra, "--out", str(out)], check=True, capture_output=True,
                       text=True, timeout=300)  # fmt: skip
        rows = json.loads(out.read_text())["people"]["predictions"]
        cells[name] = {(r["shelf"], r["mode"], r["measure"]): r["simulated"] for r in rows}
    for key, value in cells["shipped"].items():
        if key[1] == "none" and key[2] == "time_s":
            assert cells["bent"][key] == value, key
    none_errors = [k for k in cells["shipped"] if k[1] == "none" and k[2] == "tracking_error_cm"]
    assert all(cells["bent"][k] != cells["shipped"][k] for k in none_errors)
    bad = subprocess.run([*script, "--guides", str(tmp_path / "missing.npz")],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert bad.returncode == 2 and "--guides" in bad.stderr and "missing.npz" in bad.stderr


def test_the_shipped_population_co_contracts_from_its_literature_range() -> None:
    """Co-contraction is drawn from DRAW_RANGES (1-3), which the population file cannot shadow."""
    from agents.person import DRAW_RANGES, POPULATION_FILE
    from pvf_gym.paths import asset_path

    lo, hi = DRAW_RANGES["cocontraction"]
    assert (lo, hi) == (1.0, 3.0)
    drawn = [p.params.cocontraction for p in make_people(20)]
    assert all(lo <= c <= hi for c in drawn) and max(drawn) - min(drawn) > 1.0
    shipped = json.loads(asset_path(POPULATION_FILE).read_text(encoding="utf-8"))
    assert set(shipped["people"]["ranges"]) == {"speed", "route_scatter", "route_bow"}
