"""``pvf scene new`` and :func:`pvf_gym.scene.generate.write_scene`: scenes from goal points."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_gmm_import import ENDS, START, _one_line_exit_2, four_files

from pvf_gym.cli import main
from pvf_gym.scene import CupboardScene
from pvf_gym.scene.generate import R_HOME, SceneError, nearest_reachable, write_scene

ARM6_START = np.array([0.42, -0.40, 0.175])
"""The 6-DoF arm's start in ``arm6_cupboard.xml``, and its two goals below."""
ARM6_GOALS = {"upper": (0.665, 0.0, 0.335), "lower": (0.665, 0.0, 0.015)}


@pytest.mark.parametrize("kind", ["boards", "shelves", "compartments"])
@pytest.mark.parametrize("arm", ["iiwa14", "arm6"])
def test_the_scene_stands_alone_and_puts_the_arm_at_the_start(
    tmp_path: Path, arm: str, kind: str
) -> None:
    goals, start = (ENDS, START) if arm == "iiwa14" else (ARM6_GOALS, ARM6_START)
    out = tmp_path / "deep" / "my_scene.xml"
    out.parent.mkdir()
    report = write_scene(goals, out, start, arm, kind)
    text = out.read_text()
    assert "<include" not in text
    # Loaded by plain MuJoCo from another folder: nothing is looked up beside the file.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = f"import mujoco; m = mujoco.MjModel.from_xml_path({str(out)!r}); print(m.nq)"
    done = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, capture_output=True,
                          text=True, check=True)  # fmt: skip
    scene = CupboardScene(out)
    assert int(done.stdout) == scene.nq == (7 if arm == "iiwa14" else 6)
    assert scene.tasks == tuple(goals)
    scene.reset()
    np.testing.assert_allclose(scene.wrist_position, start, atol=1e-4)
    np.testing.assert_allclose(scene.wrist_rotation, R_HOME, atol=1e-4)
    offset = scene.object_position - scene.wrist_position
    for name, goal in goals.items():
        np.testing.assert_allclose(scene.goal_position(name), goal, atol=1e-6)
        np.testing.assert_allclose(scene.place_position(name), np.array(goal) + offset, atol=1e-6)
        q, ok = scene.solve_ik(np.array(goal), R_HOME)
        assert ok and scene.min_clearance(q)[0] > 0.0
    assert scene.min_clearance(distmax=1.0)[0] == pytest.approx(report.home_clearance)
    walls = [scene.model.geom(g).name for g in scene.cupboard_geom_ids]
    assert ("cupboard_back" in walls) == (kind != "boards")
    assert any(w.startswith("cupboard_ceiling_") for w in walls) == (kind == "compartments")


def test_an_unreachable_goal_names_the_nearest_reachable_point(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    goals = tmp_path / "goals.csv"
    goals.write_text("name,x,y,z\nnear,0.865,0,0.3\nfar,1.6,0,0.3\n")
    out = tmp_path / "s.xml"
    argv = ["scene", "new", "--goals", str(goals), "--out", str(out), "--start", "0.62,-0.4,0.36"]
    _one_line_exit_2(argv, capsys, "goal 'far' (1.600, 0.000, 0.300)", "nearest reachable point")
    assert not out.exists()
    scene = CupboardScene()  # the same arm and home region as the scene that was refused
    near = nearest_reachable(scene, START, np.array([1.6, 0.0, 0.3]), scene.home_qpos)
    assert scene.solve_ik(near, R_HOME)[1]
    beyond = near + 0.01 * (np.array([1.6, 0.0, 0.3]) - START) / np.linalg.norm(
        np.array([1.6, 0.0, 0.3]) - START
    )
    assert not scene.solve_ik(beyond, R_HOME, q_init=scene.solve_ik(near, R_HOME)[0])[1]


def test_start_defaults_to_the_guides_common_start_and_transform_moves_both(
    tmp_path: Path,
) -> None:
    lib = tmp_path / "lib.npz"
    assert main(["guides", "import", *map(str, four_files(tmp_path)), "--out", str(lib)]) == 0
    goals = tmp_path / "goals.csv"
    assert main(["guides", "ends", str(lib), "--out", str(goals)]) == 0
    out = tmp_path / "s.xml"
    shift = np.array([0.0, 0.05, -0.02])
    argv = ["scene", "new", "--goals", str(goals), "--out", str(out), "--guides", str(lib),
            "--transform", ",".join(map(str, shift))]  # fmt: skip
    assert main(argv) == 0
    scene = CupboardScene(out)
    scene.reset()
    from pvf_gym.guides import GuideLibrary

    starts = GuideLibrary.load(lib).evaluate(np.zeros(4))[0]
    np.testing.assert_allclose(scene.wrist_position, starts.mean(axis=0) + shift, atol=1e-4)
    site = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, "goal_shelf3")
    np.testing.assert_allclose(scene.model.site_pos[site], np.array(ENDS["shelf3"]) + shift,
                               atol=0.02)  # fmt: skip


def test_bad_scene_inputs_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = ["--out", str(tmp_path / "s.xml")]
    good = tmp_path / "goals.csv"
    good.write_text("name,x,y,z\na,0.865,0,0.3\n")
    start = ["--start", "0.62,-0.4,0.36"]
    cases = [
        ("name,x,y\na,1,2\n", start, "line 1 must be the header name,x,y,z"),
        ("name,x,y,z\na,1,2\n", start, "line 2: expected name,x,y,z"),
        ("name,x,y,z\na,1,2,x\n", start, "line 2"),
        ("name,x,y,z\na,0.8,0,0.3\na,0.8,0,0.4\n", start, "line 3: goal 'a' given twice"),
        ("name,x,y,z\n", start, "no goals after the header"),
        ("name,x,y,z\na,0.865,0,0.3\n", [], "give --start X,Y,Z"),
        ("name,x,y,z\na,0.865,0,0.3\n", ["--start", "1,2"], "--start '1,2'"),
        ("name,x,y,z\na,0.865,0,0.3\n", [*start, "--transform", "a,b,c"], "--transform"),
        ("name,x,y,z\na,0.865,0,-0.55\n", start, "below the floor"),
        ("name,x,y,z\na,0.62,-0.4,0.45\n", start, "touches"),
    ]
    for text, extra, needle in cases:
        good.write_text(text)
        _one_line_exit_2(["scene", "new", "--goals", str(good), *out, *extra], capsys, needle)
        assert not (tmp_path / "s.xml").exists()
    _one_line_exit_2(["scene", "new", "--goals", str(tmp_path / "no.csv"), *out, *start], capsys,
                     "does not exist")  # fmt: skip
    good.write_text("name,x,y,z\na,0.865,0,0.3\n")
    _one_line_exit_2(["scene", "new", "--goals", str(good), "--out", str(tmp_path / "s.txt"),
                      *start], capsys, "must end in .xml")  # fmt: skip
    with pytest.raises(SceneError, match="unknown kind 'tower'"):
        write_scene({"a": (0.865, 0, 0.3)}, tmp_path / "s.xml", START, kind="tower")
    assert os.listdir(tmp_path) == ["goals.csv"]


def test_the_cli_choices_are_the_library_choices() -> None:
    from pvf_gym.cli import scene as cli_scene
    from pvf_gym.scene import generate

    assert cli_scene.KINDS == generate.KINDS
    assert cli_scene.ARMS == tuple(generate.ARMS)
