"""Behaviour of pvf_gym/Cupboard-v0: API conformance, physics, guidance and faults."""

from __future__ import annotations

import os
import pickle
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import pvf_gym
from agents import StraightPushOperator
from pvf_gym.benchmark import run_episode
from pvf_gym.envs import CupboardEnv

MODES = ("none", "single", "multi")


@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_and_sb3_check_env_pass_without_warnings(mode: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(CupboardEnv(assistance=mode), skip_render_check=True)
        sb3_check_env(CupboardEnv(assistance=mode), warn=True)


def test_both_registration_spellings_make_the_env() -> None:
    env = gym.make("pvf_gym:pvf_gym/Cupboard-v0")
    assert env.spec is not None and env.spec.max_episode_steps == pvf_gym.MAX_EPISODE_STEPS
    assert isinstance(gym.make(pvf_gym.ENV_ID).unwrapped, CupboardEnv)
    # 500 steps of 10 physics steps of 2 ms: the documented 10 s limit.
    assert env.unwrapped.dt * env.spec.max_episode_steps == pytest.approx(10.0)


def _rollout(env: gym.Env, seed: int, steps: int) -> list:
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-0.5, 0.5, 3).astype(np.float32)
        )
        out.append((obs, info, reward))
        if terminated or truncated:
            obs, info = env.reset()
    return out


def _assert_same(a: list, b: list) -> None:
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1].keys() == rb[1].keys()
        for key in ra[1]:
            np.testing.assert_array_equal(
                np.asarray(ra[1][key]), np.asarray(rb[1][key]), err_msg=key
            )


def test_seeded_determinism_over_200_steps() -> None:
    a = _rollout(gym.make(pvf_gym.ENV_ID), seed=3, steps=200)
    b = _rollout(gym.make(pvf_gym.ENV_ID), seed=3, steps=200)
    _assert_same(a, b)
    c = _rollout(gym.make(pvf_gym.ENV_ID), seed=4, steps=5)
    assert not np.array_equal(a[0][0], c[0][0]), "a different seed must change the start state"


def test_pickle_round_trip_rebuilds_an_equal_env() -> None:
    env = CupboardEnv(assistance="single", task="lower", max_force=30.0)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.assistance == "single" and clone.task == "lower" and clone.max_force == 30.0
    _assert_same(_rollout(env, seed=1, steps=20), _rollout(clone, seed=1, steps=20))


def test_async_vector_env_steps() -> None:
    envs = gym.make_vec(pvf_gym.ENV_ID, num_envs=2, vectorization_mode="async")
    try:
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, 15)
        for _ in range(3):
            obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 3), dtype=np.float32))
        assert np.isfinite(obs).all() and reward.shape == (2,)
        assert info["guide_probabilities"].shape == (2, 2)
    finally:
        envs.close()


def test_gravity_compensation_holds_the_wrist_in_none_mode() -> None:
    env = CupboardEnv(assistance="none", reset_noise_scale=0.0)
    obs, info = env.reset(seed=0)
    start = info["ee_position"]
    for _ in range(100):  # 2 s
        obs, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated
    drift = np.linalg.norm(info["ee_position"] - start)
    assert drift < 1e-3, f"wrist drifted {1000 * drift:.2f} mm in 2 s with gravity compensation"
    assert np.all(info["assistance_force"] == 0.0)


def test_none_mode_reports_unapplied_probabilities_and_moving_carts() -> None:
    env = CupboardEnv(assistance="none", task="upper")
    obs, info = env.reset(seed=0)
    op = StraightPushOperator(max_force=env.max_force)
    for _ in range(30):
        obs, _, _, _, info = env.step(op(obs, info))
    p = info["guide_probabilities"]
    assert p.shape == (2,) and p.sum() == pytest.approx(1.0) and np.all(p >= 0)
    assert np.any(info["guide_phases"] > 0.0), "carts follow the wrist even without guidance"
    assert np.all(info["assistance_force"] == 0.0)


@pytest.mark.parametrize("guides", ["learned", "spline"])
@pytest.mark.parametrize("task", ["upper", "lower"])
def test_multi_mode_settles_onto_the_nearby_guide(task: str, guides: str) -> None:
    env = CupboardEnv(assistance="multi", task=task, reset_noise_scale=0.0, guides=guides)
    env.reset(seed=0)
    i = env.guide_names.index(task)
    other = 1 - i
    rail, rail_other = env.rails[i], env.rails[other]
    # A point at mid-rail, pushed 2 cm away from the other guide.
    j = len(rail) // 2
    away = rail[j] - rail_other[np.argmin(np.linalg.norm(rail_other - rail[j], axis=1))]
    tangent = (rail[j + 1] - rail[j - 1]) / np.linalg.norm(rail[j + 1] - rail[j - 1])
    away -= (away @ tangent) * tangent  # perpendicular to the rail
    start = rail[j] + 0.02 * away / np.linalg.norm(away)
    obs, info = env.reset(seed=0, options={"wrist_position": start})
    np.testing.assert_allclose(info["ee_position"], start, atol=1e-4)
    assert info["tracking_error"] > 0.015
    for _ in range(100):  # 2 s of zero operator force
        obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
    assert info["guide_probabilities"][i] > 0.99
    gaps = np.linalg.norm(rail - info["ee_position"], axis=1)
    k = int(np.argmin(gaps))
    assert gaps[k] < 0.005, f"wrist rests {100 * gaps[k]:.1f} cm from guide '{task}'"
    # It may still glide along the rail (the guide leaves that direction free, as in the
    # paper), but not across it.
    tangent = rail[min(k + 1, len(rail) - 1)] - rail[max(k - 1, 0)]
    tangent /= np.linalg.norm(tangent)
    v = obs[3:6].astype(float)
    assert np.linalg.norm(v - (v @ tangent) * tangent) < 0.005


@pytest.mark.parametrize(("guides", "guided"), [("learned", "single"), ("spline", "multi")])
@pytest.mark.parametrize("task", ["upper", "lower"])
def test_straight_push_succeeds_with_guides_and_collides_without(
    task: str, guides: str, guided: str
) -> None:
    """A straight push at the goal hits the cupboard; its task's guide carries it in.

    In "multi" on the learned (people's) guides the wider lower tube holds a straight push
    toward the upper shelf (the price of unknown intent: the leaderboard's straight push);
    the hand-placed spline guides have equal tubes, and carry it in "multi" too.
    """
    results = {}
    for mode in ("none", guided):
        env = gym.make(pvf_gym.ENV_ID, assistance=mode, task=task, guides=guides)
        results[mode] = run_episode(
            env, StraightPushOperator(max_force=env.unwrapped.max_force), seed=0
        )
    assert results[guided].success and results[guided].n_collisions == 0
    assert results["none"].n_collisions >= 1


def test_info_keys_and_types() -> None:
    env = CupboardEnv()
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([0.1, 0.2, 0.0], dtype=np.float32))
    shapes = {"ee_position": (3,), "goal_position": (3,), "guide_probabilities": (2,),
              "guide_phases": (2,), "operator_force": (3,), "assistance_force": (3,)}  # fmt: skip
    for key, shape in shapes.items():
        assert np.asarray(info[key]).shape == shape, key
    assert isinstance(info["task"], str) and isinstance(info["n_collisions"], int)
    for key in ("collision", "success", "physics_error"):
        assert isinstance(info[key], bool), key
    np.testing.assert_allclose(info["operator_force"], [4.0, 8.0, 0.0], rtol=1e-6)
    np.testing.assert_allclose(obs[0:3], info["ee_position"], rtol=1e-6)
    np.testing.assert_allclose(obs[12:15], info["assistance_force"] / 40.0, rtol=1e-5, atol=1e-6)
    terms = ["reward_progress", "reward_success", "reward_collision", "reward_effort"]
    assert reward == pytest.approx(sum(info[t] for t in terms))
    assert info["reward_effort"] == pytest.approx(-0.01 * (0.1**2 + 0.2**2), rel=1e-6)


def test_lyapunov_in_info_matches_an_independent_computation() -> None:
    import mujoco

    env = CupboardEnv(assistance="multi", task="upper")
    obs, info = env.reset(seed=2)
    op = StraightPushOperator(max_force=env.max_force)
    for _ in range(15):
        obs, _, _, _, info = env.step(op(obs, info))
    model, data = env.scene.model, env.scene.data
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    means, _, _ = env.guides.evaluate(info["guide_phases"])
    eps = means - info["ee_position"]
    V = 0.5 * data.qvel @ M @ data.qvel + 0.5 * 700.0 * np.sum(
        info["guide_probabilities"] * (eps**2).sum(1)
    )
    assert info["lyapunov"] == pytest.approx(V, rel=1e-9)


def test_bad_actions_raise_and_out_of_range_actions_are_clipped() -> None:
    env = CupboardEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0], dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf, 0, 0], dtype=np.float32))
    _, _, _, _, info = env.step(np.array([5.0, -5.0, 0.5], dtype=np.float32))
    np.testing.assert_allclose(info["operator_force"], [40.0, -40.0, 20.0])


def test_bad_kwargs_raise_listing_valid_values() -> None:
    with pytest.raises(
        ValueError, match="unknown assistance mode 'full'.*'none', 'single', 'multi'"
    ):
        CupboardEnv(assistance="full")
    with pytest.raises(ValueError, match="unknown task 'middle'.*'upper', 'lower'"):
        CupboardEnv(task="middle")
    with pytest.raises(ValueError, match="unknown render_mode"):
        CupboardEnv(render_mode="ascii")
    with pytest.raises(FileNotFoundError, match="no_such_guides.npz"):
        CupboardEnv(guides="no_such_guides.npz")
    env = CupboardEnv()
    with pytest.raises(ValueError, match="unknown task 'attic'"):
        env.reset(options={"task": "attic"})


def test_physics_blow_up_is_reported_not_hidden() -> None:
    env = CupboardEnv()
    obs, info = env.reset(seed=0)
    env.scene.data.qvel[:] = 1e12  # an impossible state MuJoCo will reject
    obs, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    assert info["physics_error"] and terminated
    assert np.isfinite(obs).all() and np.isfinite(reward)
    for key in ("ee_position", "guide_probabilities", "assistance_force"):
        assert np.isfinite(info[key]).all(), key
    assert np.isfinite(info["lyapunov"]) and np.isfinite(info["tracking_error"])


def test_rgb_render_draws_guide_markers() -> None:
    import mujoco

    env = CupboardEnv(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # pragma: no cover - depends on the machine's GL
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert frame is not None and frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    plain = mujoco.Renderer(env.scene.model, 120, 160)
    plain.update_scene(env.scene.data, camera="overview")
    bare = plain.render()
    plain.close()
    changed = np.any(frame != bare, axis=2).mean()
    assert changed > 0.002, "the guide rails and carts should be visible in the frame"
    env.close()


class _PlainGuides:
    """A user-defined GuideSet (not a built-in class): the env must use its Python loop."""

    def __init__(self, inner) -> None:  # noqa: ANN001 - any GuideSet
        self._inner = inner

    @property
    def names(self) -> list[str]:
        return self._inner.names

    def __len__(self) -> int:
        return len(self._inner)

    def evaluate(self, phases):  # noqa: ANN001, ANN201
        return self._inner.evaluate(phases)

    def evaluate_into(self, phases, means, jacobians, covariances) -> None:  # noqa: ANN001
        self._inner.evaluate_into(phases, means, jacobians, covariances)


@pytest.mark.parametrize("mode", ["none", "multi"])
def test_compiled_and_python_physics_loops_agree(mode: str) -> None:
    fast = CupboardEnv(assistance=mode, task="upper", guides="spline")
    slow = CupboardEnv(assistance=mode, task="upper", guides=_PlainGuides(fast.guides))
    assert fast.compiled and not slow.compiled
    op = StraightPushOperator(max_force=40.0)
    obs_f, info_f = fast.reset(seed=5)
    obs_s, info_s = slow.reset(seed=5)
    for _ in range(60):
        obs_f, r_f, term_f, _, info_f = fast.step(op(obs_f, info_f))
        obs_s, r_s, term_s, _, info_s = slow.step(op(obs_s, info_s))
        np.testing.assert_allclose(obs_f, obs_s, rtol=0, atol=1e-6)
        assert info_f["n_collisions"] == info_s["n_collisions"] and term_f == term_s
        assert info_f["lyapunov"] == pytest.approx(info_s["lyapunov"], rel=1e-9, abs=1e-12)
        if term_f:
            break
    if mode == "none":
        assert info_f["n_collisions"] >= 1, "the comparison should cover contacts too"
