"""Tasks come from data: any number of guides with any names, any scene meeting the contract."""

from __future__ import annotations

import os
import re
import shutil
import warnings
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym.envs import CupboardEnv
from pvf_gym.guides import SplineGuides
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene

START = np.array([0.62, -0.4, 0.36])


def _three_guides(scale: float = 1.0) -> SplineGuides:
    """Three reaches from the start to points in front of the cupboard, named a, b, c.

    The first ends 1.6 cm from the scene's goal_upper, so the library belongs to the scene
    (``gym.make`` refuses one with no guide within 5 cm of a goal); b and c end elsewhere.
    """
    ends = [
        np.array([0.85, 0.00, 0.53]),
        np.array([0.55, 0.05, 0.30]),
        np.array([0.45, -0.15, 0.60]),
    ]
    vias = [scale * np.array([START, 0.5 * (START + e) + [-0.05, 0.0, 0.0], e]) for e in ends]
    return SplineGuides(vias, [0.03, 0.03, 0.03], ["a", "b", "c"])


def test_three_guides_with_their_own_names_are_the_tasks_in_every_mode() -> None:
    guides = _three_guides()
    for mode in ("none", "single", "multi"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the shipped scene's tasks match none of a, b, c
            env = gym.make(pvf_gym.ENV_ID, assistance=mode, guides=guides)
        u = env.unwrapped
        assert u.tasks == ("a", "b", "c")
        for i, task in enumerate(u.tasks):
            obs, info = env.reset(seed=i, options={"task": task})
            assert info["task"] == task and info["guide_probabilities"].shape == (3,)
            # A guide-only task: its goal is the guide's end point, its place the object there.
            np.testing.assert_allclose(info["goal_position"], u.rails[i][-1], atol=1e-12)
            np.testing.assert_allclose(obs[6:9], u.rails[i][-1], atol=1e-6)
            obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
            assert np.isfinite(obs).all() and not info["physics_error"]
            if mode == "single":
                w = u.controller.weights
                assert w[i] == 1.0 and w.sum() == 1.0
        with pytest.raises(ValueError, match=r"unknown task 'upper'.*\('a', 'b', 'c'\)"):
            env.reset(options={"task": "upper"})


def test_a_guide_named_after_a_scene_site_takes_the_site_goal() -> None:
    shipped = CupboardScene()
    guides = _three_guides()
    guides = SplineGuides(guides.via_points, [0.03] * 3, ["upper", "b", "c"])
    env = CupboardEnv(guides=guides, task="upper")
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["goal_position"], shipped.goal_position("upper"))
    assert not np.allclose(info["goal_position"], env.rails[0][-1])


def test_guides_that_match_no_scene_task_warn_once_at_make() -> None:
    with pytest.warns(UserWarning, match=r"match none of the tasks \['upper', 'lower'\]"):
        CupboardEnv(guides=_three_guides())


def test_a_library_of_another_scene_is_refused_naming_its_nearest_guide(tmp_path: Path) -> None:
    vias = [np.array(v) for v in _three_guides().via_points]
    vias[0][-1] = [0.60, 0.10, 0.55]  # now no guide ends within 5 cm of a goal
    far = SplineGuides(vias, [0.03] * 3, ["a", "b", "c"])
    with pytest.raises(ValueError, match=r"no guide ends within 5 cm of a goal of cupboard\.xml's "
                       r"tasks; the nearest, guide 'a', .* 28\.4 cm from goal_upper .*xml_file="):  # fmt: skip
        CupboardEnv(guides=far)
    # A scene that defines no tasks takes every goal from the guides: nothing to belong to.
    env = CupboardEnv(guides=far, xml_file=str(bare_cupboard(tmp_path)))
    assert env.scene.tasks == () and env.tasks == ("a", "b", "c")


def bare_cupboard(folder: Path) -> Path:
    """The shipped cupboard without its goal and place sites (a scene with no tasks), in ``folder``."""
    text = asset_path("cupboard.xml").read_text()
    bare = "\n".join(line for line in text.splitlines()
                     if 'name="goal_' not in line and 'name="place_' not in line)  # fmt: skip
    shutil.copy(asset_path("iiwa14.xml"), folder / "iiwa14.xml")
    (folder / "bare_cupboard.xml").write_text(bare)
    return folder / "bare_cupboard.xml"


def test_a_library_in_millimetres_is_refused_at_make() -> None:
    with pytest.raises(
        ValueError, match=r"guide 'a' passes .* beyond its reach of 1\.15 m.*metres"
    ):
        CupboardEnv(guides=_three_guides(scale=1000.0))


def test_the_single_guide_case_works() -> None:
    one = SplineGuides([_three_guides().via_points[0]], [0.03], ["only"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = CupboardEnv(guides=one, assistance="multi")
    _, info = env.reset(seed=0)
    assert env.tasks == ("only",) and info["guide_probabilities"].tolist() == [1.0]


def _scene_copy(tmp_path: Path, edit: tuple[str, str]) -> Path:
    """The shipped scene and arm copied to ``tmp_path`` with one text edit in either file."""
    arm, scene = asset_path("iiwa14.xml").read_text(), asset_path("cupboard.xml").read_text()
    assert edit[0] in arm + scene
    (tmp_path / "iiwa14.xml").write_text(arm.replace(*edit))
    path = tmp_path / "my_scene.xml"
    path.write_text(scene.replace(*edit))
    return path


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        (
            ('<site name="wrist"', '<site name="hand"'),
            "no site 'wrist' (where the operator pushes)",
        ),
        (('<site name="object"', '<site name="box"'), "no site 'object'"),
        (
            ('<contact name="cupboard_contact"', '<contact name="touch"'),
            "no sensor 'cupboard_contact'",
        ),
        (('<key name="home"', '<key name="rest"'), "no key 'home' (the start pose)"),
        (
            ('<site name="place_lower"', '<site name="spot_lower"'),
            "task 'lower' has no site 'place_lower'",
        ),
        (('ctrlrange="-40 40"/>', 'ctrlrange="-40 50"/>'), "ctrlrange must be ± the torque limit"),
    ],
)
def test_scene_contract_errors_name_the_file_and_what_is_missing(
    tmp_path: Path, edit: tuple[str, str], reason: str
) -> None:
    path = _scene_copy(tmp_path, edit)
    with pytest.raises(ValueError) as err:
        CupboardEnv(xml_file=path)
    assert str(path) in str(err.value) and reason in str(err.value)


def test_an_undriven_joint_breaks_the_contract(tmp_path: Path) -> None:
    shutil.copy(asset_path("cupboard.xml"), tmp_path / "cupboard.xml")
    arm = asset_path("iiwa14.xml").read_text()
    arm = re.sub(r'\s*<motor name="tau7"[^>]*/>', "", arm)
    (tmp_path / "iiwa14.xml").write_text(arm)
    with pytest.raises(ValueError, match=r"joints without an actuator: \['joint7'\]"):
        CupboardScene(tmp_path / "cupboard.xml")


def test_collision_is_the_contact_sensor(tmp_path: Path) -> None:
    scene = CupboardScene()
    goal = scene.goal_position("upper")
    # Push the wrist's IK target into the cupboard's side wall: in contact, by both counts.
    q, _ = scene.solve_ik(goal + [0.0, -0.27, 0.0], scene.wrist_rotation)
    scene.reset(qpos=q)
    assert scene.in_collision() and scene.data.ncon > 0
    assert scene.data.sensordata[scene.contact_sensor_adr] == scene.data.ncon
    scene.reset()
    assert not scene.in_collision() and scene.data.ncon == 0


def test_the_docs_state_the_contract_the_loader_checks() -> None:
    from pvf_gym.scene import SCENE_CONTRACT

    page = (Path(__file__).resolve().parents[1] / "docs" / "environment.md").read_text()
    assert SCENE_CONTRACT in page
