"""A person as the operator, without a display: the hand, its coupling, the keyboard, the
viewer's guards (with a stand-in for MuJoCo's window), pacing, and the no-display error.

The real window is exercised by ``tests/test_gui.py`` under Xvfb.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from standin_viewer import StandInHandle

import pvf_gym
from pvf_gym.envs import CupboardEnv
from pvf_gym.envs import viewer as viewer_module
from pvf_gym.envs.hand import HAND_STIFFNESS, HandCoupling, HandOperator, KeyboardOperator
from pvf_gym.envs.scripted_mouse import drag_pixels
from pvf_gym.envs.viewer import HumanViewer, NoDisplayError, PacedClock, project
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene
from pvf_gym.scene.cupboard import HAND_BODY, HAND_GEOM_GROUP


# ------------------------------------------------------------------ the hand in the scene
def test_hand_is_a_massless_collision_free_mocap_body_put_on_the_wrist() -> None:
    scene = CupboardScene()
    m = scene.model
    hand = scene.hand_body_id
    assert m.body(hand).name == HAND_BODY and m.body_mocapid[hand] == scene.hand_mocap_id >= 0
    geoms = np.flatnonzero(m.geom_bodyid == hand)
    assert len(geoms) == 1 and m.geom_group[geoms[0]] == HAND_GEOM_GROUP
    assert m.geom_contype[geoms[0]] == 0 and m.geom_conaffinity[geoms[0]] == 0
    assert m.body_mass[hand] == 0.0 and m.body_jntnum[hand] == 0
    scene.reset(qpos=scene.home_qpos + 0.05)
    np.testing.assert_array_equal(scene.hand_position, scene.wrist_position)
    np.testing.assert_array_equal(scene.data.xpos[hand], scene.wrist_position)


def test_the_hand_leaves_the_arm_dynamics_bit_for_bit_unchanged(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The same torques give the same motion as the file compiled without the hand."""
    from pvf_gym.scene import cupboard

    scene = CupboardScene()
    monkeypatch.setattr(cupboard, "_add_hand", lambda spec: None)
    plain = cupboard._compile_with_gravity_compensation(asset_path("cupboard.xml"))
    assert plain.nbody == scene.model.nbody - 1
    data = mujoco.MjData(plain)
    data.qpos[:] = scene.data.qpos
    scene.data.mocap_pos[scene.hand_mocap_id] += 0.3  # far from the wrist: must not matter
    rng = np.random.default_rng(0)
    for _ in range(300):
        torque = rng.uniform(-20.0, 20.0, scene.nv)
        scene.data.ctrl[:] = data.ctrl[:] = torque
        mujoco.mj_step(scene.model, scene.data)
        mujoco.mj_step(plain, data)
    np.testing.assert_array_equal(scene.data.qpos, data.qpos)


def test_a_scene_with_its_own_hand_body_gets_operator_hand(tmp_path: Path) -> None:
    xml = asset_path("cupboard.xml").read_text().replace(
        '<body name="cupboard"', '<body name="hand" pos="2 2 0"><geom size="0.01"/></body>\n'
        '    <body name="cupboard"'
    )  # fmt: skip
    (tmp_path / "scene.xml").write_text(xml)
    (tmp_path / "iiwa14.xml").write_text(asset_path("iiwa14.xml").read_text())
    scene = CupboardScene(tmp_path / "scene.xml")
    assert scene.model.body(scene.hand_body_id).name == "operator_hand"
    assert scene.model.body_mocapid[scene.hand_body_id] >= 0


# ------------------------------------------------------------------ the coupling
def test_coupling_is_a_spring_damper_clipped_in_norm_not_per_axis() -> None:
    c = HandCoupling(stiffness=400.0, damping=25.0, max_force=40.0)
    f = c.force(np.array([0.05, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.2, 0.0]))
    np.testing.assert_allclose(f, [20.0, -5.0, 0.0])
    big = c.force(np.array([0.3, 0.4, 0.0]), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(big, [24.0, 32.0, 0.0])  # 40 N along (0.6, 0.8)
    with pytest.raises(ValueError, match="max_force=0.0 must be a finite number > 0"):
        HandCoupling(max_force=0.0)
    with pytest.raises(ValueError, match="stiffness=-1.0 must be a finite number >= 0"):
        HandCoupling(stiffness=-1.0)


def test_hand_operator_force_is_the_action_and_the_wrist_follows_the_hand() -> None:
    env = gym.make(pvf_gym.ENV_ID, assistance="none")
    obs, info = env.reset(seed=0)
    op = HandOperator(env)
    np.testing.assert_array_equal(op(obs, info), np.zeros(3))  # hands on, at rest: 0 N
    start = info["ee_position"].copy()
    target = start + np.array([0.06, 0.04, 0.05])
    env.unwrapped.scene.hand_position[:] = target
    action = op(obs, info)
    expected = HAND_STIFFNESS * (target - start) / env.unwrapped.max_force
    np.testing.assert_allclose(action, expected, rtol=1e-6)
    obs, _, _, _, info = env.step(action)
    np.testing.assert_allclose(info["operator_force"], expected * 40.0, rtol=1e-6)
    assert info["reward_effort"] < 0.0
    for _ in range(100):
        obs, _, _, _, info = env.step(op(obs, info))
    assert np.linalg.norm(info["ee_position"] - target) < 0.01
    env.close()


def test_keyboard_operator_moves_the_hand_along_the_screen_axes() -> None:
    env = gym.make(pvf_gym.ENV_ID, assistance="none")
    obs, info = env.reset(seed=0)
    u = env.unwrapped
    op = KeyboardOperator(env, step=0.02)
    cam = viewer_module.camera_id(u.scene.model, u.camera)
    right, forward = viewer_module.screen_axes(u.scene.data, cam)
    hand0 = u.scene.hand_position.copy()
    op.press(viewer_module.KEY_RIGHT)
    op.press(viewer_module.KEY_RIGHT)
    op.press(viewer_module.KEY_PAGE_UP)
    op.press(ord("A"))  # not a hand key: ignored
    action = op(obs, info)
    np.testing.assert_allclose(u.scene.hand_position - hand0, 0.04 * right + [0, 0, 0.02])
    assert action @ right > 0.0 and action[2] > 0.0
    op.press(viewer_module.KEY_UP)
    op.reset(seed=1)  # presses before an episode are dropped
    moved = u.scene.hand_position.copy()
    op(obs, info)
    np.testing.assert_array_equal(u.scene.hand_position, moved)
    # "right" on the screen of the overview camera is into +x and -y, level.
    assert right[0] > 0.5 and right[1] < 0.0 and right[2] == 0.0 and forward[2] == 0.0
    env.close()


# ------------------------------------------------------------------ pacing
class FakeTime:
    """A wall clock that only sleep advances."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def test_paced_clock_holds_simulated_time_to_wall_time() -> None:
    t = FakeTime()
    clock = PacedClock(clock=t.clock, sleep=t.sleep)
    clock.wait(0.0)
    for k in range(1, 51):
        t.now += 0.004  # the step itself took 4 ms of the 20
        clock.wait(0.02 * k)
    assert t.slept == pytest.approx([0.016] * 50)
    assert clock.realtime_factor == pytest.approx(1.0)
    assert clock.elapsed == pytest.approx((1.0, 1.0))
    clock.wait(0.0)  # a reset: re-anchored, no sleep
    assert len(t.slept) == 50 and clock.restarts == 0
    t.now += 5.0  # a 5 s pause (a countdown): not made up by running fast
    clock.wait(0.02)
    assert clock.restarts == 1
    t.now += 0.004
    clock.wait(0.04)
    assert t.slept[-1] == pytest.approx(0.016)


def test_paced_clock_reports_a_slow_machine() -> None:
    t = FakeTime()
    clock = PacedClock(max_lag=10.0, clock=t.clock, sleep=t.sleep)
    clock.wait(0.0)
    for k in range(1, 11):
        t.now += 0.025  # slower than real time: never sleeps
        clock.wait(0.02 * k)
    assert t.slept == [] and clock.realtime_factor == pytest.approx(0.8)


# ------------------------------------------------------------------ the viewer's guards
@pytest.fixture
def stand_in() -> Iterator[tuple[HumanViewer, StandInHandle, CupboardScene]]:
    scene = CupboardScene()
    handles: list[StandInHandle] = []

    def launch(model: mujoco.MjModel, data: mujoco.MjData, **kwargs: Any) -> StandInHandle:
        handles.append(StandInHandle(model, data, **kwargs))
        return handles[0]

    viewer = HumanViewer(scene.model, scene.data, "overview", scene.hand_body_id, launch=launch)
    yield viewer, handles[0], scene
    viewer.close()


def test_viewer_cancels_the_mouse_spring_and_keeps_the_hand_selected(stand_in: Any) -> None:
    viewer, handle, scene = stand_in
    assert handle.kwargs["show_left_ui"] is False and handle.kwargs["show_right_ui"] is False
    assert handle.cam.type == mujoco.mjtCamera.mjCAMERA_FIXED
    assert handle.cam.fixedcamid == scene.model.camera("overview").id
    assert handle.opt.geomgroup[HAND_GEOM_GROUP] == 1
    link = scene.model.body("link7").id
    # A drag begun on a link (double-click caught it): it becomes a drag of the hand.
    handle.perturb.select = link
    handle.perturb.active = int(mujoco.mjtPertBit.mjPERT_TRANSLATE)
    handle.perturb.refpos[:] = scene.data.xipos[link]
    viewer.show(None, [("mode", "none")], 0.0, pace=False)
    assert handle.perturb.select == scene.hand_body_id
    np.testing.assert_array_equal(handle.perturb.refpos, scene.data.xpos[scene.hand_body_id])
    assert handle.synced == 1 and not scene.data.xfrc_applied.any()
    # A double-click handled inside the same sync re-selects the link and MuJoCo writes its
    # spring into xfrc_applied: gone again before any step.
    handle.on_sync = lambda h: setattr(h.perturb, "select", link)
    viewer.show(None, [("mode", "none")], 0.0, pace=False)
    assert handle.synced == 2 and not scene.data.xfrc_applied.any()


def test_viewer_overlay_lists_the_status_and_the_real_time_factor(stand_in: Any) -> None:
    viewer, handle, _ = stand_in
    viewer.message = "task: upper"
    viewer.show(None, [("mode", "multi"), ("p(upper)", "0.97")], 0.0, pace=False)
    viewer.close()  # waits for the text thread, which hands the texts over
    left = handle.texts[-1][0]
    assert left[2].split("\n") == ["mode", "p(upper)", "real time"]
    assert left[3].split("\n")[:2] == ["multi", "0.97"]
    assert any(t[2] == "task: upper" for t in handle.texts[-1])
    assert not viewer.is_running
    viewer.show(None, [], 0.0)  # after close: nothing, no error
    assert handle.synced == 1


def test_viewer_key_listeners_get_the_presses(stand_in: Any) -> None:
    viewer, handle, _ = stand_in
    got: list[int] = []
    viewer.add_key_listener(got.append)
    handle.kwargs["key_callback"](viewer_module.KEY_SPACE)
    pressed = viewer_module.keys_pressed(viewer, [viewer_module.KEY_ENTER])
    assert not pressed()
    handle.kwargs["key_callback"](viewer_module.KEY_ENTER)
    assert pressed() and got == [viewer_module.KEY_SPACE, viewer_module.KEY_ENTER]


# ------------------------------------------------------------------ errors
def test_no_display_is_a_python_error_not_a_dead_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplayError, match="xvfb-run"):
        CupboardEnv(render_mode="human")
    # Gymnasium's check_env makes a human-mode env for its default render check.
    with pytest.raises(NoDisplayError):
        gym_check_env(gym.make(pvf_gym.ENV_ID).unwrapped)


def test_unknown_camera_is_named_for_the_human_viewer() -> None:
    with pytest.raises(ValueError, match="camera 'front' is not a camera of the scene; valid"):
        CupboardEnv(render_mode="human", camera="front")


# ------------------------------------------------------------------ where the mouse goes
def test_projection_and_drag_pixels_match_mujocos_own_drag() -> None:
    """Pixels from drag_pixels, fed to MuJoCo's mjv_movePerturb, move the hand by the delta."""
    scene = CupboardScene()
    m, d = scene.model, scene.data
    cam_id = m.camera("overview").id
    width, height = 640, 480
    cam = mujoco.MjvCamera()
    cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam_id
    scn = mujoco.MjvScene(m, 2000)
    pert = mujoco.MjvPerturb()
    mujoco.mjv_updateScene(m, d, mujoco.MjvOption(), pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    # A point on the optical axis is drawn at the centre of the image.
    axis = d.cam_xpos[cam_id] - d.cam_xmat[cam_id].reshape(3, 3)[:, 2]
    assert project(m, d, cam_id, axis, width, height) == pytest.approx((320.0, 240.0))
    pert.select = scene.hand_body_id
    mujoco.mjv_initPerturb(m, d, scn, pert)
    start = pert.refpos.copy()
    delta = np.array([0.10, -0.05, 0.08])
    vertical, horizontal = drag_pixels(m, d, cam_id, start, delta, height)
    for action, (dx, dy) in ((mujoco.mjtMouse.mjMOUSE_MOVE_V, vertical),
                             (mujoco.mjtMouse.mjMOUSE_MOVE_H, horizontal)):  # fmt: skip
        # Simulate's UiEvent passes dx/height and -dy/height with dy measured upwards.
        mujoco.mjv_movePerturb(m, d, action, dx / height, dy / height, scn, pert)
    np.testing.assert_allclose(pert.refpos - start, delta, atol=1e-9)
