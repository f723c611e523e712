"""The extra scenes shipped to prove the scene contract, each with its own guides.

The 6-DoF arm (UR5e kinematics) before the two-shelf cupboard, the iiwa before a three-shelf
cupboard, and the fork (three goals side by side whose guides share their first third):
loading, API conformance, gravity compensation, that the guides are needed and work, and
that each is registered by name.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import pvf_gym
from agents import StraightPushOperator, make_population
from pvf_gym.benchmark import run_episode
from pvf_gym.envs import CupboardEnv
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene

SCENES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "arm6": ("arm6_cupboard.xml", "arm6_cupboard_guides.npz", ("upper", "lower")),
    "three_shelves": (
        "cupboard_three_shelves.xml",
        "three_shelves_guides.npz",
        ("top", "middle", "bottom"),
    ),
    "fork": ("fork_cupboard.xml", "fork_guides.npz", ("right", "centre", "left")),
}
"""Scene file, guide library and the tasks it defines (in file order), by a short name."""
CASES = [(scene, task) for scene, (_, _, tasks) in SCENES.items() for task in tasks]
MODES = ("none", "single", "multi")


def _kwargs(scene: str, **extra: object) -> dict[str, Any]:
    """Env kwargs that load ``scene`` with its own guides (never the shipped scene's)."""
    xml, guides, _ = SCENES[scene]
    return {"xml_file": str(asset_path(xml)), "guides": str(asset_path(guides)), **extra}


@pytest.mark.parametrize("scene", SCENES)
def test_scene_loads_with_its_tasks_in_file_order(scene: str) -> None:
    """The tasks come from the scene's sites and match its guides: the env pairs them by name."""
    xml, _, tasks = SCENES[scene]
    loaded = CupboardScene(asset_path(xml))
    assert loaded.tasks == tasks
    assert loaded.model.nq == loaded.model.nv == loaded.model.nu == loaded.nq
    env = CupboardEnv(**_kwargs(scene))
    assert tuple(env.guides.names) == tasks


def test_arm6_has_six_joints_with_ur5e_masses_and_torque_limits() -> None:
    """The 6-DoF arm claims the UR5e's figures; the link masses are found by joint body."""
    scene = CupboardScene(asset_path("arm6_cupboard.xml"))
    m = scene.model
    assert scene.joint_names == (
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_1",
        "wrist_2",
        "wrist_3",
    )
    np.testing.assert_array_equal(scene.torque_limits, [150, 150, 150, 28, 28, 28])
    links = [m.jnt_bodyid[m.joint(n).id] for n in scene.joint_names]
    np.testing.assert_allclose(m.body_mass[links], [3.761, 8.058, 2.846, 1.37, 1.3, 0.365])
    assert m.body("object").mass[0] == pytest.approx(0.3)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("scene", SCENES)
def test_gymnasium_and_sb3_check_env_pass(scene: str, mode: str) -> None:
    """Another arm or cupboard changes no API: both checkers pass, warnings count as failures."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(CupboardEnv(**_kwargs(scene, assistance=mode)), skip_render_check=True)
        sb3_check_env(CupboardEnv(**_kwargs(scene, assistance=mode)), warn=True)


@pytest.mark.parametrize("scene", SCENES)
def test_gravity_compensation_holds_the_arm_at_home(scene: str) -> None:
    """The loader's gravity compensation works for any arm: at zero force it stays put."""
    env = CupboardEnv(**_kwargs(scene, assistance="none", reset_noise_scale=0.0))
    obs, info = env.reset(seed=0)
    start = info["ee_position"]
    for _ in range(100):
        obs, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated
    drift = np.linalg.norm(info["ee_position"] - start)
    assert drift < 1e-3, f"wrist drifted {1000 * drift:.2f} mm in 2 s"


@pytest.mark.parametrize(("scene", "task"), CASES)
def test_straight_push_collides_without_guides(scene: str, task: str) -> None:
    """Every task needs guidance: pushing straight at the goal unassisted hits the cupboard."""
    env = gym.make(pvf_gym.ENV_ID, **_kwargs(scene, assistance="none", task=task))
    log = run_episode(env, StraightPushOperator(max_force=env.unwrapped.max_force), seed=0)
    assert log.n_collisions >= 1


@pytest.mark.parametrize(("scene", "task"), CASES)
def test_population_member_succeeds_with_guides_in_multi(scene: str, task: str) -> None:
    """The scene's learned guides are good enough: with them a scripted user places cleanly."""
    env = gym.make(pvf_gym.ENV_ID, **_kwargs(scene, assistance="multi", task=task))
    log = run_episode(env, make_population(4, seed=0)[0], seed=0)
    assert log.success and log.n_collisions == 0


REGISTERED = {
    "pvf_gym/CupboardArm6-v0": "arm6",
    "pvf_gym/CupboardThree-v0": "three_shelves",
    "pvf_gym/Fork-v0": "fork",
}


@pytest.mark.parametrize(("env_id", "scene"), REGISTERED.items())
def test_each_scene_is_registered_with_its_scene_and_guides(env_id: str, scene: str) -> None:
    """``gym.make(id)`` loads the scene and its own guides; a user's kwargs still override."""
    xml, _, tasks = SCENES[scene]
    env = gym.make(env_id)
    assert env.unwrapped.scene.xml_path.name == xml
    assert env.unwrapped.tasks == tasks
    assert env.spec is not None and env.spec.max_episode_steps == pvf_gym.MAX_EPISODE_STEPS
    env.close()
    other = gym.make(env_id, **_kwargs("three_shelves", assistance="none"))
    assert other.unwrapped.tasks == SCENES["three_shelves"][2]
    other.close()
    assert gym.make(pvf_gym.ENV_ID).unwrapped.tasks == ("upper", "lower")


def _shared_gap(rails: np.ndarray) -> float:
    """Largest distance of a point of one guide's first third from another guide's mean."""
    third = rails.shape[1] // 3 + 1
    return max(
        float(np.linalg.norm(rails[i, :third, None] - rails[j][None], axis=2).min(axis=1).max())
        for i in range(len(rails))
        for j in range(len(rails))
        if i != j
    )


def test_fork_guides_share_their_first_third_and_goals_are_close() -> None:
    """The fork's claim: recognition has nothing to go on for the first third of the way."""
    env = gym.make("pvf_gym/Fork-v0").unwrapped
    goals = np.array([env.task_goal(t) for t in env.tasks])
    assert max(np.linalg.norm(a - b) for a in goals for b in goals) <= 0.20
    rails = np.array(env.rails)
    assert _shared_gap(rails) < 0.025  # scripts/design_fork.py's SHARED_TUBE
    ends = rails[:, -1]
    assert min(np.linalg.norm(ends[i] - ends[j]) for i in range(3) for j in range(i + 1, 3)) > 0.06


def test_paper_weighting_traps_a_straight_push_on_the_fork() -> None:
    """Pushing straight at 20 N, multi with the paper's weights stalls on a wrong guide."""
    env = gym.make("pvf_gym/Fork-v0", assistance="multi", task="centre")
    log = run_episode(
        env, StraightPushOperator(max_force=env.unwrapped.max_force, force_limit=20.0), seed=0
    )
    from pvf_gym.benchmark.measures import episode_measures

    m = episode_measures(log, "multi")
    assert not log.success and m["trapped_s"] > 5.0 and m["final_guide"] not in ("", "centre")
    single = gym.make("pvf_gym/Fork-v0", assistance="single", task="centre")
    log = run_episode(
        single, StraightPushOperator(max_force=single.unwrapped.max_force, force_limit=20.0), seed=0
    )
    assert log.success
