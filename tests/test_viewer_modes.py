"""What a person sees in each assistance mode, read off the viewer's scene and overlay.

The unassisted condition ("none") draws no guide rail and no cart and shows no
probability; "single" draws and shows only the task's guide; "multi" all of them. Checked
on the geoms the env adds to the viewer's ``MjvScene`` (``user_scn``) and on the overlay
lines handed to the viewer, with the stand-in handle of ``tests/standin_viewer.py``. Also:
``pvf play``'s status values fit beside the prompt, and the scripted-drag helpers plan
drags that MuJoCo's own drag arithmetic turns into the intended hand motion.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np
import pytest
from standin_viewer import StandInHandle

from pvf_gym.envs import cupboard
from pvf_gym.envs import viewer as viewer_module
from pvf_gym.envs.cupboard import CupboardEnv
from pvf_gym.envs.markers import guide_colour, visible_guides

CAPSULE, SPHERE = int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_SPHERE)


@pytest.fixture
def handles(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[StandInHandle]]:
    """Every viewer opens a stand-in handle (no display), unpaced."""
    import mujoco.viewer

    made: list[StandInHandle] = []

    def launch(model: Any, data: Any, **kwargs: Any) -> StandInHandle:
        made.append(StandInHandle(model, data, **kwargs))
        return made[-1]

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch)
    monkeypatch.setattr(viewer_module, "check_display", lambda: None)
    monkeypatch.setattr(cupboard, "check_display", lambda: None)
    monkeypatch.setattr(viewer_module.PacedClock, "wait", lambda self, t: None)
    yield made


def _shown(env: CupboardEnv, handle: StandInHandle) -> tuple[list[tuple[int, Any]], list[str]]:
    """The user geoms (type, rgb) drawn in the last frame and the overlay's status labels."""
    scn = handle.user_scn
    geoms = [(int(scn.geoms[i].type), np.round(scn.geoms[i].rgba[:3], 3)) for i in range(scn.ngeom)]
    env.unwrapped.viewer.close()  # hands the last texts over
    labels = handle.texts[-1][0][2].split("\n")
    return geoms, labels


def _guide_geoms(geoms: list[tuple[int, Any]], guide: int) -> list[int]:
    colour = np.round(guide_colour(guide)[:3], 3)
    return [kind for kind, rgb in geoms if np.array_equal(rgb, colour)]


@pytest.mark.parametrize("task", ["upper", "lower"])
def test_the_unassisted_condition_shows_no_guide_and_no_probability(
    handles: list[StandInHandle], task: str
) -> None:
    env = CupboardEnv(assistance="none", render_mode="human")
    env.reset(seed=0, options={"task": task})
    env.step(np.zeros(3, dtype=np.float32))
    env.render()
    geoms, labels = _shown(env, handles[-1])
    assert all(_guide_geoms(geoms, i) == [] for i in range(len(env.guide_names)))
    assert [kind for kind, _ in geoms] == [SPHERE]  # the goal only
    assert not any(label.startswith("p(") for label in labels), labels
    assert "tracking error" not in labels  # the distance to the hidden guide
    assert labels[:2] == ["mode", "task"] and "operator force" in labels


@pytest.mark.parametrize("task", ["upper", "lower"])
def test_single_shows_only_the_tasks_guide(handles: list[StandInHandle], task: str) -> None:
    env = CupboardEnv(assistance="single", render_mode="human")
    env.reset(seed=0, options={"task": task})
    env.render()
    geoms, labels = _shown(env, handles[-1])
    mine = env.guide_names.index(task)
    segments = len(env._drawn_rails[mine]) - 1
    assert _guide_geoms(geoms, mine) == [CAPSULE] * segments + [SPHERE]
    assert all(_guide_geoms(geoms, i) == [] for i in range(len(env.guide_names)) if i != mine)
    assert [label for label in labels if label.startswith("p(")] == [f"p({task})"]


def test_multi_shows_every_guide(handles: list[StandInHandle]) -> None:
    env = CupboardEnv(assistance="multi", render_mode="human")
    env.reset(seed=0, options={"task": "upper"})
    env.render()
    geoms, labels = _shown(env, handles[-1])
    for i in range(len(env.guide_names)):
        assert _guide_geoms(geoms, i) == [CAPSULE] * (len(env._drawn_rails[i]) - 1) + [SPHERE]
    assert [label for label in labels if label.startswith("p(")] == [
        f"p({name})" for name in env.guide_names
    ]


def test_visible_guides_rule() -> None:
    assert visible_guides("none", 3, 1) == []
    assert visible_guides("single", 3, 1) == [1]
    assert visible_guides("multi", 3, 1) == [0, 1, 2]


def test_rgb_array_frames_follow_the_same_rule() -> None:
    size = {"render_mode": "rgb_array", "width": 96, "height": 72}
    counts = {}
    for mode in ("none", "single", "multi"):
        env = CupboardEnv(assistance=mode, **size)
        env.reset(seed=0, options={"task": "upper"})
        env.render()
        plain = mujoco.Renderer(env.model, 72, 96)
        plain.update_scene(env.data, camera="overview")
        counts[mode] = env._renderer.scene.ngeom - plain.scene.ngeom
        plain.close()
        env.close()
    probe = CupboardEnv()
    rails = [len(r) - 1 for r in probe._drawn_rails]
    upper = rails[probe.guide_names.index("upper")]
    assert counts == {"none": 1, "single": upper + 2, "multi": sum(rails) + len(rails) + 1}


# ------------------------------------------------------------------ pvf play's status panel
def test_play_status_values_are_short(
    handles: list[StandInHandle], tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every block's status values fit beside the centred prompt (none was clipped)."""
    from pvf_gym.cli import main, play

    seen: list[list[tuple[str, str]]] = []

    def act(handle: StandInHandle) -> None:
        handle.press(viewer_module.KEY_SPACE)
        for texts in handle.texts:
            labels, values = texts[0][2].split("\n"), texts[0][3].split("\n")
            seen.append(list(zip(labels, values, strict=True)))
        handle.texts.clear()

    original = StandInHandle.sync

    def sync(self: StandInHandle) -> None:
        act(self)
        original(self)

    monkeypatch.setattr(StandInHandle, "sync", sync)
    monkeypatch.setattr(play, "RESULT_SECONDS", 0.0)
    assert main(["play", "--participant", "P1", "--tasks", "upper", "--trials", "1",
                 "--familiarisation", "0", "--countdown", "0", "--out",
                 str(tmp_path / "study")]) == 0  # fmt: skip
    blocks = {dict(lines).get("guides") for lines in seen} - {None}
    assert blocks == set(play.MODE_TEXT.values())
    longest = max(len(value) for lines in seen for label, value in lines if label in ("block", "guides"))
    assert longest <= play.STATUS_WIDTH
    none_lines = [lines for lines in seen if dict(lines).get("guides") == play.MODE_TEXT["none"]]
    assert none_lines and not any(label.startswith("p(") for lines in none_lines for label, _ in lines)


# ------------------------------------------------------------------ scripted drags
def test_plan_hand_drag_moves_the_hand_to_the_target_under_mujocos_drag() -> None:
    """The planned drags, fed to MuJoCo's mjv_movePerturb, take the hand to the target."""
    from pvf_gym.envs.scripted_mouse import plan_hand_drag

    env = CupboardEnv()
    env.reset(seed=0, options={"task": "upper"})
    m, d = env.model, env.data
    width, height = 853, 640
    target = env.task_goal("upper")
    drags = plan_hand_drag(env, target, width, height)
    assert [g.horizontal for g in drags] == [False, True]
    cam = mujoco.MjvCamera()
    cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, m.camera("overview").id
    scn = mujoco.MjvScene(m, 2000)
    pert = mujoco.MjvPerturb()
    mujoco.mjv_updateScene(m, d, mujoco.MjvOption(), pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    pert.select = env.scene.hand_body_id
    mujoco.mjv_initPerturb(m, d, scn, pert)
    hand = env.scene.hand_position.copy()
    for g in drags:
        action = mujoco.mjtMouse.mjMOUSE_MOVE_H if g.horizontal else mujoco.mjtMouse.mjMOUSE_MOVE_V
        mujoco.mjv_movePerturb(m, d, action, g.motion[0] / height, g.motion[1] / height, scn, pert)
    np.testing.assert_allclose(pert.refpos - hand, target - hand, atol=1e-9)
    # The first drag starts on the hand: its projection is where the window shows it.
    assert drags[0].start == viewer_module.project(m, d, cam.fixedcamid, hand, width, height)
