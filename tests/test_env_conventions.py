"""Gymnasium conventions a new user relies on: reset order, copies, model/data, reset options."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import pvf_gym
from pvf_gym.envs import CupboardEnv


def test_step_before_reset_raises_reset_needed_also_unwrapped() -> None:
    with pytest.raises(ResetNeeded):
        CupboardEnv().step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ResetNeeded):
        gym.make(pvf_gym.ENV_ID).step(np.zeros(3, dtype=np.float32))
    fresh = pickle.loads(pickle.dumps(CupboardEnv()))
    with pytest.raises(ResetNeeded):
        fresh.step(np.zeros(3, dtype=np.float32))


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)


@pytest.mark.parametrize("energy_tank", [False, True])
def test_deepcopy_continues_identically_for_50_steps(energy_tank: bool) -> None:
    env = gym.make(pvf_gym.ENV_ID, task=None, energy_tank=energy_tank)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(20):  # a state away from the start: carts moved, weights changed
        env.step(rng.uniform(-1, 1, 3).astype(np.float32))
    twin = copy.deepcopy(env)
    assert twin.unwrapped is not env.unwrapped
    assert twin.unwrapped.data is not env.unwrapped.data
    actions = rng.uniform(-1, 1, (50, 3)).astype(np.float32)
    for action in actions:
        a = env.step(action)
        b = twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        _same(a[4], b[4])
    # The random generator is carried too: the next episode starts from the same draw.
    _same(env.reset()[1], twin.reset()[1])
    # The copy is independent: stepping only the original leaves the copy where it was.
    before = twin.unwrapped.data.qpos.copy()
    env.step(np.ones(3, dtype=np.float32))
    np.testing.assert_array_equal(twin.unwrapped.data.qpos, before)


def test_deepcopy_before_reset_still_needs_reset() -> None:
    with pytest.raises(ResetNeeded):
        copy.deepcopy(CupboardEnv()).step(np.zeros(3, dtype=np.float32))


def test_model_and_data_are_the_scenes() -> None:
    env = gym.make(pvf_gym.ENV_ID)
    env.reset(seed=0)
    u = env.unwrapped
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)
    assert u.model is u.scene.model and u.data is u.scene.data
    wrist = mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_SITE, "wrist")
    _, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
    np.testing.assert_array_equal(u.data.site_xpos[wrist], info["ee_position"])


def test_unreachable_wrist_position_says_ik_failed_and_what_is_reachable() -> None:
    env = CupboardEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError) as err:
        env.reset(options={"wrist_position": [0.5, 0.0, 0.5]})
    text = str(err.value)
    assert "inverse kinematics" in text and "start orientation held" in text
    # 0.5, 0, 0.5 is sqrt(0.25 + 0.3425²) = 0.61 m from the first joint (0, 0, 0.1575),
    # inside the 1.15 m bound (0.36 + 0.42 + 0.40 + 0.126 - 0.1575 + ... of the chain).
    assert "0.61 m from the arm's first joint" in text and "within the arm's reach" in text
    assert "the goal of 'upper' [0.865, 0, 0.525]" in text
    anchor = np.array([0.0, 0.0, 0.1575])
    dist = np.concatenate([np.linalg.norm(r - anchor, axis=1) for r in env.rails])
    assert f"{dist.min():.2f}-{dist.max():.2f} m from the first joint" in text  # the guides' span
    with pytest.raises(ResetNeeded):  # a failed reset leaves no episode to step
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match=r"2\.03 m from the arm's first joint, beyond"):
        env.reset(options={"wrist_position": [2.0, 0.0, 0.5]})
    # Points the message calls reachable are: the IK puts the wrist on the goal.
    _, info = env.reset(options={"wrist_position": [0.865, 0.0, 0.525]})
    np.testing.assert_allclose(info["ee_position"], [0.865, 0.0, 0.525], atol=1e-4)


def test_qvel_beyond_the_joint_speed_limits_is_refused_naming_value_and_limit() -> None:
    env = CupboardEnv()
    with pytest.raises(ValueError) as err:
        env.reset(options={"qvel": np.full(7, 100.0)})
    text = str(err.value)
    # joint1's limit is the iiwa 14's 85 deg/s = 1.4835 rad/s.
    assert "100 rad/s at joint 'joint1'" in text and "speed limit of 1.48 rad/s" in text
    qvel = np.zeros(7)
    qvel[3] = -1.4  # joint4: 75 deg/s = 1.309 rad/s
    with pytest.raises(ValueError, match=r"-1\.4 rad/s at joint 'joint4'.*1\.31 rad/s"):
        env.reset(options={"qvel": qvel})
    qvel[3] = -1.3
    env.reset(options={"qvel": qvel})
    np.testing.assert_array_equal(env.data.qvel, qvel)


def test_shipped_scenes_carry_their_data_sheet_speed_limits() -> None:
    import math

    from pvf_gym.paths import asset_path
    from pvf_gym.scene import CupboardScene
    from pvf_gym.scene.limits import joint_speed_limits

    iiwa = joint_speed_limits(CupboardScene())
    np.testing.assert_allclose(np.degrees(iiwa), [85, 85, 100, 75, 130, 135, 135], atol=1e-4)
    arm6 = joint_speed_limits(CupboardScene(asset_path("arm6_cupboard.xml")))
    np.testing.assert_allclose(arm6, np.full(6, math.pi), atol=1e-6)


def test_mujoco_warnings_go_to_info_and_no_log_file_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    handler = mujoco.get_mju_user_warning()
    env = CupboardEnv(max_force=1e12)  # deliberately unstable: a push of 1e12 N
    _, info = env.reset(seed=0)
    assert info["physics_warning"] == ""
    _, _, terminated, _, info = env.step(np.ones(3, dtype=np.float32))
    assert info["physics_error"] and terminated
    text = info["physics_warning"]
    assert text.startswith("Nan, Inf or huge value in QACC at DOF") and "unstable" in text
    assert "Time = " in text, "the text MuJoCo's handler got, not one rebuilt from counters"
    _, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
    assert not info["physics_error"] and info["physics_warning"] == "" and not terminated
    assert list(tmp_path.iterdir()) == [], "MuJoCo must not write MUJOCO_LOG.TXT"
    assert "WARNING" not in capfd.readouterr().out
    assert mujoco.get_mju_user_warning() is handler, "the previous handler is restored"


def test_counted_warnings_without_text_are_spelled_out() -> None:
    from pvf_gym.scene.mujoco_log import counter_text

    numbers = np.zeros(int(mujoco.mjtWarning.mjNWARNING), dtype=np.int32)
    lastinfo = np.zeros_like(numbers)
    assert counter_text(numbers, lastinfo) == ""
    numbers[mujoco.mjtWarning.mjWARN_BADQVEL] = 2
    lastinfo[mujoco.mjtWarning.mjWARN_BADQVEL] = 3
    assert counter_text(numbers, lastinfo) == (
        f"{mujoco.mju_warningText(mujoco.mjtWarning.mjWARN_BADQVEL, 3)} (2x)"
    )
    assert "QVEL at DOF 3" in counter_text(numbers, lastinfo)
