"""Tests of the cupboard scene: the arm's published figures, collision filtering, dynamics
sanity, the default guides' clearances and the accessors the env relies on."""

from __future__ import annotations

import itertools
import json
import os

# Headless rendering backend; MuJoCo reads it once, when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.interpolate import CubicSpline  # noqa: E402

from pvf_gym.paths import asset_path  # noqa: E402
from pvf_gym.scene import CupboardScene  # noqa: E402
from pvf_gym.scene.mujoco_log import WarningCatcher  # noqa: E402

# KUKA LBR iiwa 14 R820 data sheet (see the header of assets/iiwa14.xml)
JOINT_LIMITS_DEG = np.array([170, 120, 170, 120, 170, 120, 175], float)
TORQUE_LIMITS = np.array([320, 320, 176, 176, 110, 40, 40], float)
DATASHEET_MASS = 30.0  # kg, "approx. 30 kg"; the model's links sum to 30.61 kg
ARM_BODIES = ("base", *(f"link{i}" for i in range(1, 8)))

# Home orientation of the wrist: tool axis (z) along world +x, wrist x pointing down.
R_HOME = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


@pytest.fixture(scope="module")
def scene() -> CupboardScene:
    return CupboardScene()


@pytest.fixture(scope="module")
def guides() -> dict[str, np.ndarray]:
    doc = json.loads(asset_path("spline_guides.json").read_text())
    assert doc["format_version"] == 1 and doc["units"] == "m" and doc["kind"] == "spline"
    return {g["name"]: np.asarray(g["via_points"], float) for g in doc["guides"]}


def _spline(points: np.ndarray) -> CubicSpline:
    """Chord-length cubic spline on s in [0, 1], natural end conditions."""
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    return CubicSpline(chord / chord[-1], points, bc_type="natural")


def _sweep_clearance(scene: CupboardScene, path: np.ndarray) -> float:
    """Smallest robot-to-cupboard distance along ``path`` with the home orientation held."""
    q = scene.home_qpos.copy()
    worst = np.inf
    for p in path:
        q, ok = scene.solve_ik(p, R_HOME, q_init=q)
        assert ok, f"IK failed at {p}"
        worst = min(worst, scene.min_clearance(q)[0])
    return worst


# ------------------------------------------------------------------ model figures
def test_loads_from_asset_path_with_seven_dofs(scene: CupboardScene) -> None:
    assert scene.xml_path == asset_path("cupboard.xml")
    assert scene.model.nq == scene.model.nv == scene.model.nu == 7
    assert scene.nq == scene.nv == 7
    np.testing.assert_array_equal(scene.dof_ids, np.arange(7))
    assert scene.dt == pytest.approx(0.002)
    assert scene.model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def test_missing_scene_file_is_named(tmp_path) -> None:
    missing = tmp_path / "nope.xml"
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        CupboardScene(missing)


def test_joint_and_torque_limits_match_datasheet(scene: CupboardScene) -> None:
    m = scene.model
    for i in range(7):
        joint = m.joint(f"joint{i + 1}")
        np.testing.assert_allclose(
            np.degrees(joint.range), [-JOINT_LIMITS_DEG[i], JOINT_LIMITS_DEG[i]], atol=1e-3
        )
        act = m.actuator(f"tau{i + 1}")
        assert act.trnid[0] == joint.id and act.gear[0] == 1.0
        assert m.actuator_ctrllimited[act.id]
        np.testing.assert_array_equal(act.ctrlrange, [-TORQUE_LIMITS[i], TORQUE_LIMITS[i]])
    np.testing.assert_array_equal(scene.torque_limits, TORQUE_LIMITS)
    # Gravity is compensated by MuJoCo's gravcomp on every body from joint 1 down, applied
    # by the actuators and clamped with the motor torque to the joint's limit.
    arm = {int(m.jnt_bodyid[m.joint("joint1").id])}
    for body in range(m.nbody):
        if int(m.body_parentid[body]) in arm:
            arm.add(body)
    for body in range(m.nbody):
        assert m.body_gravcomp[body] == (1.0 if body in arm else 0.0), m.body(body).name
    assert {m.body("object").id, m.body("link7").id} <= arm
    for i in range(7):
        j = m.joint(f"joint{i + 1}").id
        assert m.jnt_actgravcomp[j] and m.jnt_actfrclimited[j]
        np.testing.assert_array_equal(m.jnt_actfrcrange[j], [-TORQUE_LIMITS[i], TORQUE_LIMITS[i]])


def test_arm_mass_close_to_datasheet(scene: CupboardScene) -> None:
    """Base plus the seven links within 5 % of the data sheet's ~30 kg (gripper and box apart)."""
    mass = sum(scene.model.body(b).mass[0] for b in ARM_BODIES)
    assert abs(mass - DATASHEET_MASS) / DATASHEET_MASS < 0.05, mass


def test_link_offsets(scene: CupboardScene) -> None:
    """Base->J2 0.36 m, J2->J4 0.42 m, J4->J6 0.40 m, J6->flange 0.126 m (arm straight up)."""
    d = mujoco.MjData(scene.model)
    mujoco.mj_forward(scene.model, d)
    z = {b: d.body(b).xpos[2] for b in ("link2", "link4", "link6")}
    assert z["link2"] == pytest.approx(0.36)
    assert z["link4"] - z["link2"] == pytest.approx(0.42)
    assert z["link6"] - z["link4"] == pytest.approx(0.40)
    assert d.site("wrist").xpos[2] - z["link6"] == pytest.approx(0.126)


# ------------------------------------------------------------------ collision filtering
def test_only_robot_vs_cupboard_pairs_can_collide(scene: CupboardScene) -> None:
    """Check contype/conaffinity of every geom pair: a pair that MuJoCo may collide must be
    one robot/object geom and one cupboard geom; margins are zero and there are no explicit
    pairs, so ``ncon > 0`` means penetration of exactly such a pair."""
    m = scene.model
    assert m.npair == 0 and m.nexclude == 0
    assert not np.any(m.geom_margin) and not np.any(m.geom_gap)
    robot_bodies = {m.body(b).id for b in ARM_BODIES} | {m.body("gripper").id, m.body("object").id}
    robot = {g for g in range(m.ngeom) if m.geom_bodyid[g] in robot_bodies}
    cupboard = {g for g in range(m.ngeom) if m.geom(g).name.startswith("cupboard_")}
    assert len(cupboard) >= 8 and {"object", "link7_collision"} <= {m.geom(g).name for g in robot}
    allowed = 0
    for g1, g2 in itertools.combinations(range(m.ngeom), 2):
        can = (m.geom_contype[g1] & m.geom_conaffinity[g2]) or (
            m.geom_contype[g2] & m.geom_conaffinity[g1]
        )
        if can:
            assert {g1, g2} & robot and {g1, g2} & cupboard, (m.geom(g1).name, m.geom(g2).name)
            allowed += 1
    assert allowed == len(robot) * len(cupboard)  # and every robot geom can hit every board


def test_home_has_no_contact_and_a_wall_pose_has_only_cupboard_contacts(
    scene: CupboardScene,
) -> None:
    scene.reset()
    mujoco.mj_forward(scene.model, scene.data)
    assert not scene.in_collision() and scene.contact_pairs() == []
    assert scene.min_clearance()[0] >= 0.02
    # 30 % along the straight line to the upper goal the gripper is inside the -y side wall
    target = scene.wrist_position + 0.3 * (scene.goal_position("upper") - scene.wrist_position)
    q, ok = scene.solve_ik(target, R_HOME)
    assert ok
    scene.reset(q)
    pairs = scene.contact_pairs()
    assert scene.in_collision() and pairs
    for a, b in pairs:
        assert a.startswith("cupboard_") != b.startswith("cupboard_"), (a, b)
    assert any("cupboard_side_right" in p for p in pairs)
    scene.reset()


# ------------------------------------------------------------------ keyframe, goals, guides
def test_home_keyframe_pose_and_margins(scene: CupboardScene) -> None:
    scene.reset()
    start = scene.model.site("start").pos
    np.testing.assert_allclose(scene.wrist_position, start, atol=1e-4)
    np.testing.assert_allclose(scene.wrist_rotation, R_HOME, atol=1e-4)
    margin = np.radians(JOINT_LIMITS_DEG) - np.abs(scene.home_qpos)
    assert margin.min() >= np.radians(15.0)
    # elbow up: J4 above the shoulder
    assert scene.data.body("link4").xpos[2] > scene.data.body("link2").xpos[2]


def test_goals_places_and_object_offset(scene: CupboardScene) -> None:
    scene.reset()
    offset = scene.object_position - scene.wrist_position
    np.testing.assert_allclose(offset, [0.16, 0.0, -0.025], atol=1e-4)
    # The shipped scene's tasks are read from its goal_/place_ sites, in model order.
    assert scene.tasks == ("upper", "lower")
    for task in scene.tasks:
        np.testing.assert_allclose(
            scene.place_position(task), scene.goal_position(task) + offset, atol=1e-4
        )
        shelf = scene.model.geom(f"cupboard_shelf_{task}")
        object_bottom = scene.place_position(task)[2] - 0.035
        assert 0.02 <= object_bottom - (shelf.pos[2] + shelf.size[2]) <= 0.04
    assert scene.goal_position("upper")[2] > scene.goal_position("lower")[2]
    with pytest.raises(ValueError, match="no task 'middle'.*upper, lower"):
        scene.goal_position("middle")
    with pytest.raises(ValueError, match="no site 'goal_top'"):
        scene.place_position("top")


def test_guide_file_matches_start_and_goals(
    scene: CupboardScene, guides: dict[str, np.ndarray]
) -> None:
    assert set(guides) == set(scene.tasks)
    doc = json.loads(asset_path("spline_guides.json").read_text())
    assert all(g["tube_std"] == 0.03 for g in doc["guides"])
    for task, points in guides.items():
        assert 4 <= len(points) <= 6
        np.testing.assert_allclose(points[0], scene.model.site("start").pos, atol=1e-9)
        np.testing.assert_allclose(points[-1], scene.goal_position(task), atol=1e-9)


def test_straight_push_collides_and_spline_guides_stay_clear(
    scene: CupboardScene, guides: dict[str, np.ndarray]
) -> None:
    """IK at samples of each path, orientation held: the straight line start -> goal drives
    the robot into the cupboard, the smooth spline through the via-points clears it by 2 cm."""
    s = np.linspace(0.0, 1.0, 120)
    start = scene.model.site("start").pos
    for task in scene.tasks:
        line = start + s[:, None] * (scene.goal_position(task) - start)
        assert _sweep_clearance(scene, line) < 0.0, f"straight push to {task} does not collide"
        clearance = _sweep_clearance(scene, _spline(guides[task])(s))
        assert clearance >= 0.02, f"{task} guide clears the cupboard by only {clearance:.4f} m"


# ------------------------------------------------------------------ dynamics and accessors
def test_gravity_compensation_holds_home(scene: CupboardScene) -> None:
    """ctrl = 0: the actuators' gravcomp alone holds the arm, the wrist drifts < 1 mm in 2 s."""
    scene.reset()
    x0 = scene.wrist_position.copy()
    warnings = scene.warning_count()
    for _ in range(int(round(2.0 / scene.dt))):
        scene.step1()
        scene.data.ctrl[:] = 0.0
        scene.step2()
    assert np.linalg.norm(scene.wrist_position - x0) < 1e-3
    assert scene.warning_count() == warnings
    assert not scene.in_collision()
    # The compensation is applied as actuator torque, not as a passive force.
    np.testing.assert_allclose(scene.data.qfrc_actuator, scene.gravity, atol=1e-9)


def test_gravity_torque_is_g_of_q_exactly(scene: CupboardScene) -> None:
    """qfrc_gravcomp = the bias torque at zero velocity (RNE), at random poses, in motion too."""
    rng = np.random.default_rng(0)
    probe = mujoco.MjData(scene.model)
    for _ in range(5):
        q = rng.uniform(scene.joint_ranges[:, 0], scene.joint_ranges[:, 1])
        scene.reset(qpos=q, qvel=rng.normal(size=7))
        probe.qpos[:] = scene.data.qpos
        probe.qvel[:] = 0.0
        mujoco.mj_forward(scene.model, probe)
        np.testing.assert_allclose(scene.gravity, probe.qfrc_bias, rtol=1e-12, atol=1e-12)
        assert np.linalg.norm(scene.bias - scene.gravity) > 1e-3  # C q̇ is not in it
    scene.reset()


def test_without_compensation_the_arm_falls(scene: CupboardScene) -> None:
    """The previous test can fail: with gravcomp off and ctrl = 0 the wrist sags by centimetres."""
    saved = scene.model.body_gravcomp.copy()
    scene.model.body_gravcomp[:] = 0.0
    try:
        scene.reset()
        x0 = scene.wrist_position.copy()
        for _ in range(250):
            scene.step1()
            scene.data.ctrl[:] = 0.0
            scene.step2()
        assert np.linalg.norm(scene.wrist_position - x0) > 0.01
    finally:
        scene.model.body_gravcomp[:] = saved
        scene.reset()


def test_apply_wrist_force_equals_jacobian_transpose(scene: CupboardScene) -> None:
    scene.reset()
    scene.data.qfrc_applied[:] = 7.0  # stale values must be replaced, not added to
    force = np.array([12.0, -5.0, 3.0])
    scene.apply_wrist_force(force)
    jacp, jacr = np.zeros((3, scene.nv)), np.zeros((3, scene.nv))
    mujoco.mj_jacSite(scene.model, scene.data, jacp, None, scene.wrist_site_id)
    np.testing.assert_allclose(scene.data.qfrc_applied, jacp.T @ force, atol=1e-10)
    scene.wrist_jacobian(jacp, jacr)
    np.testing.assert_allclose(scene.data.qfrc_applied, jacp.T @ force, atol=1e-10)
    assert np.all(scene.data.xfrc_applied == 0.0)
    scene.reset()


def test_accessors_and_frames(scene: CupboardScene) -> None:
    qvel = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.6, 0.7])
    scene.reset(qvel=qvel)
    d = scene.data
    vel6 = np.zeros(6)
    mujoco.mj_objectVelocity(scene.model, d, mujoco.mjtObj.mjOBJ_SITE, scene.wrist_site_id, vel6, 0)
    np.testing.assert_allclose(scene.wrist_velocity, vel6[3:], atol=1e-12)  # world frame, linear
    mass = np.zeros((scene.nv, scene.nv))
    scene.mass_matrix(mass)
    np.testing.assert_allclose(mass, mass.T)
    assert np.all(np.linalg.eigvalsh(mass) > 0)
    assert np.shares_memory(scene.bias, d.qfrc_bias)
    np.testing.assert_array_equal(scene.bias, d.qfrc_bias[scene.dof_ids])
    np.testing.assert_array_equal(scene.object_position, d.site_xpos[scene.object_site_id])
    R = scene.wrist_rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    scene.reset()
    np.testing.assert_array_equal(d.qvel, 0.0)
    np.testing.assert_array_equal(d.qpos, scene.home_qpos)


def test_warning_count_sees_bad_physics(tmp_path, monkeypatch) -> None:
    # Stepped outside the env, bad physics goes through MuJoCo's default warning handler,
    # which appends to MUJOCO_LOG.TXT in the current folder; the env's WarningCatcher is
    # what keeps the text instead, so it guards these steps as the env does.
    monkeypatch.chdir(tmp_path)
    scene = CupboardScene()
    assert scene.warning_count() == 0
    scene.data.qvel[0] = np.nan
    with WarningCatcher() as catcher:
        scene.step1()
        scene.step2()
    assert scene.warning_count() > 0
    assert "Nan, Inf or huge value in QVEL" in catcher.take()
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


# ------------------------------------------------------------------ rendering
def test_overview_camera_renders() -> None:
    scene = CupboardScene()
    try:
        renderer = mujoco.Renderer(scene.model, 240, 320)
    except Exception as exc:  # any GL failure here means "no headless GL on this machine"
        pytest.skip(f"offscreen rendering unavailable (MUJOCO_GL={os.environ['MUJOCO_GL']}): {exc}")
    try:
        renderer.update_scene(scene.data, camera="overview")
        img = renderer.render()
    finally:
        renderer.close()
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    assert img.std() > 10.0
