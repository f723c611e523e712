"""The native batched vector env: bit for bit the same as N single envs in SyncVectorEnv."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pvf_gym
from pvf_gym.envs.vector import CupboardVectorEnv
from pvf_gym.guides import load_guides
from pvf_gym.paths import asset_path


def _native(n: int, **kwargs: Any) -> gym.vector.VectorEnv:
    return gym.make_vec(pvf_gym.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        **kwargs)  # fmt: skip


def _sync(n: int, mode: AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any) -> Any:
    return gym.vector.SyncVectorEnv(
        [lambda: gym.make(pvf_gym.ENV_ID, **kwargs) for _ in range(n)], autoreset_mode=mode
    )


def _assert_same_info(a: dict[str, Any], b: dict[str, Any], where: str) -> None:
    assert list(a) == list(b), where
    for key, value in b.items():
        if isinstance(value, dict):
            _assert_same_info(a[key], value, f"{where} {key}")
        elif value.dtype == object and key == "final_obs":
            for x, y in zip(a[key], value, strict=True):
                assert (x is None and y is None) or np.array_equal(x, y), f"{where} {key}"
        else:
            assert a[key].dtype == value.dtype, f"{where} {key}: {a[key].dtype} != {value.dtype}"
            assert np.array_equal(a[key], value), f"{where} {key}: {a[key]} != {value}"


def _assert_same_run(native: Any, sync: Any, actions: np.ndarray, seed: int = 7) -> None:
    obs_a, info_a = native.reset(seed=seed)
    obs_b, info_b = sync.reset(seed=seed)
    assert np.array_equal(obs_a, obs_b) and obs_a.dtype == obs_b.dtype
    _assert_same_info(info_a, info_b, "reset")
    for t, action in enumerate(actions):
        out_a, out_b = native.step(action), sync.step(action)
        for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
            assert out_a[k].dtype == out_b[k].dtype, f"step {t} {name}"
            assert np.array_equal(out_a[k], out_b[k]), f"step {t} {name}"
        _assert_same_info(out_a[4], out_b[4], f"step {t}")


def test_steps_truncation_and_next_step_autoreset_equal_single_envs() -> None:
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1.5, 1.5, (30, 3, 3)).astype(np.float32)  # beyond ±1: clipped
    native = _native(3, max_episode_steps=12)
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    _assert_same_run(native, _sync(3, max_episode_steps=12), actions)
    truncated = [native.step(a)[3] for a in actions[:13]]
    assert any(t.all() for t in truncated), "the run reached the time limit"


def test_termination_and_same_step_autoreset_equal_single_envs() -> None:
    loose = {"success_tolerance": 10.0, "success_speed": 10.0, "max_episode_steps": 5}
    actions = np.zeros((6, 2, 3), np.float32)
    native = _native(2, autoreset_mode=AutoresetMode.SAME_STEP, **loose)
    _assert_same_run(native, _sync(2, AutoresetMode.SAME_STEP, **loose), actions)
    native.reset(seed=0)
    _, _, terminated, _, info = native.step(actions[0])
    assert terminated.all() and info["_final_obs"].all(), "every copy succeeded at once"
    assert info["final_info"]["success"].all()
    _assert_same_run(_native(2, **loose), _sync(2, **loose), actions)


def test_a_physics_error_in_one_copy_equals_the_single_env() -> None:
    kwargs = {"max_force": 1e12}
    actions = np.zeros((4, 2, 3), np.float32)
    actions[:, 0] = 1.0  # only copy 0 is pushed into instability
    native = _native(2, **kwargs)
    _assert_same_run(native, _sync(2, **kwargs), actions)
    native.reset(seed=7)
    info = native.step(actions[0])[4]
    assert info["physics_error"].tolist() == [True, False] and info["physics_warning"][0]


def test_bad_actions_and_stepping_before_reset_are_refused() -> None:
    env = CupboardVectorEnv(num_envs=2)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros((2, 3)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 3\), got \(3,\)"):
        env.step(np.zeros(3))
    bad = np.zeros((2, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="action of env 1 must be finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="num_envs=0 must be >= 1"):
        CupboardVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match=r"num_threads=0 must be >= 1"):
        CupboardVectorEnv(num_envs=1, num_threads=0)


def _singles(n: int, **kwargs: Any) -> list[gym.Env]:
    return [gym.make(pvf_gym.ENV_ID, **kwargs) for _ in range(n)]


def _assert_rows_equal_singles(
    native: Any, singles: list[gym.Env], actions: np.ndarray, seed: int, options: list[dict]
) -> None:
    """Each copy of ``native`` (reset with per-copy options) equals a single env alone."""
    per_copy = {key: [o[key] for o in options] for key in options[0]}
    obs, info = native.reset(seed=seed, options=per_copy)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=seed + i, options=options[i])
        assert np.array_equal(obs[i], o)
        for key, value in inf.items():
            assert np.array_equal(np.asarray(info[key][i]), np.asarray(value)), f"reset {i} {key}"
    for t, action in enumerate(actions):
        obs, reward, terminated, truncated, info = native.step(action)
        for i, env in enumerate(singles):
            o, r, term, trunc, inf = env.step(action[i])
            assert np.array_equal(obs[i], o) and reward[i] == r, f"step {t} copy {i}"
            assert terminated[i] == term and truncated[i] == trunc, f"step {t} copy {i}"
            for key, value in inf.items():
                assert np.array_equal(np.asarray(info[key][i]), np.asarray(value)), (
                    f"step {t} copy {i} {key}"
                )


def test_assistance_and_task_per_copy_equal_single_envs() -> None:
    """Per-copy reset options: each copy runs its own mode and task, bit for bit."""
    options = [
        {"assistance": "none", "task": "upper"},
        {"assistance": "single", "task": "lower"},
        {"assistance": "multi", "task": "upper"},
    ]
    actions = np.random.default_rng(3).uniform(-1, 1, (15, 3, 3)).astype(np.float32)
    # Two threads fixed: the slices run on two threads and still equal the single envs.
    native = _native(3, autoreset_mode=AutoresetMode.DISABLED, num_threads=2)
    assert native.unwrapped.num_threads == 2
    _assert_rows_equal_singles(native, _singles(3), actions, 11, options)
    modes = [env.controller.mode for env in native.unwrapped.envs]
    assert modes == ["none", "single", "multi"]
    weights = native.step(np.zeros((3, 3), np.float32))[4]["guide_weights"]
    assert weights[0].tolist() == [0.0, 0.0]  # "none": no guide acts
    assert sorted(weights[1].tolist()) == [0.0, 1.0]  # "single": the task's guide alone
    assert weights[2].sum() == pytest.approx(1.0)  # "multi": the paper's weights sum to 1
    with pytest.raises(ValueError, match="'task' has 2 entries for 3 copies"):
        native.reset(options={"task": ["upper", "lower"]})


def test_reset_mask_resets_only_the_masked_copies() -> None:
    native = _native(2, autoreset_mode=AutoresetMode.DISABLED)
    single = gym.make(pvf_gym.ENV_ID)
    obs, _ = native.reset(seed=0)
    for _ in range(5):
        obs, *_ = native.step(np.full((2, 3), 0.3, np.float32))
    mask = np.array([False, True])
    new_obs, info = native.reset(seed=[None, 42], options={"reset_mask": mask, "task": "lower"})
    assert np.array_equal(new_obs[0], obs[0]), "copy 0 was not reset"
    reset_obs, reset_info = single.reset(seed=42, options={"task": "lower"})
    assert np.array_equal(new_obs[1], reset_obs) and info["task"][1] == "lower"
    assert info["_task"].tolist() == [False, True]
    with pytest.raises(ValueError, match="reset_mask must be a numpy bool array"):
        native.reset(options={"reset_mask": [True, False]})
    with pytest.raises(ValueError, match="at least one copy"):
        native.reset(options={"reset_mask": np.zeros(2, np.bool_)})


def test_disabled_autoreset_holds_finished_copies_until_reset() -> None:
    """Autoreset off: a copy that finished is not stepped (state, obs kept, reward 0) until reset."""
    native = _native(2, autoreset_mode=AutoresetMode.DISABLED, max_episode_steps=3)
    single = gym.make(pvf_gym.ENV_ID)
    native.reset(seed=[5, 6])
    single.reset(seed=6)
    push = np.full((2, 3), 0.4, np.float32)
    for _ in range(2):
        native.step(push)
        single.step(push[1])
    native.reset(seed=[None, 6], options={"reset_mask": np.array([False, True])})
    single.reset(seed=6)
    single.step(push[1])
    obs, _, _, truncated, _ = native.step(push)  # copy 0's third step: it truncates
    assert truncated.tolist() == [True, False]
    envs = native.unwrapped.envs
    held_time, held_obs = envs[0].data.time, obs[0].copy()
    for _ in range(2):
        obs, rewards, _, truncated, info = native.step(push)
        expected = single.step(push[1])
        assert envs[0].data.time == held_time, "a held copy was stepped"
        assert np.array_equal(obs[0], held_obs) and rewards[0] == 0.0 and truncated[0]
        assert np.array_equal(obs[1], expected[0]) and rewards[1] == expected[1]
    assert truncated[1], "copy 1 truncates after its own three steps"
    obs, _ = native.reset(seed=[7, None], options={"reset_mask": np.array([True, False])})
    moved = native.step(push)[0]
    assert not np.array_equal(moved[0], obs[0]), "a reset copy steps again"


class _PlainGuides:
    """A user's own GuideSet (no compiled form), delegating to a built-in one."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.names = inner.names

    def __len__(self) -> int:
        return len(self._inner)

    def evaluate(self, phases: np.ndarray) -> Any:
        return self._inner.evaluate(phases)

    def evaluate_into(self, phases: Any, means: Any, jacobians: Any, cov: Any) -> None:
        self._inner.evaluate_into(phases, means, jacobians, cov)


def test_user_guide_sets_step_in_python_and_equal_single_envs() -> None:
    guides = _PlainGuides(load_guides(asset_path("spline_guides.json")))
    actions = np.random.default_rng(5).uniform(-1, 1, (4, 2, 3)).astype(np.float32)
    native = CupboardVectorEnv(num_envs=2, max_episode_steps=50, guides=guides)
    assert not native.envs[0].compiled
    _assert_same_run(native, _sync(2, max_episode_steps=50, guides=guides), actions)


@pytest.mark.parametrize("vectorization_mode", ["vector_entry_point", "sync", "async"])
def test_make_vec_with_spec_and_rgb_array(vectorization_mode: str) -> None:
    """Gymnasium's ``test_make_vec_with_spec`` assertions, with ``render_mode="rgb_array"``."""
    # Async workers are spawned, not forked: a forked child inherits this process's EGL
    # context (other tests render here) and its renderer hangs.
    extra = {"vector_kwargs": {"context": "spawn"}} if vectorization_mode == "async" else {}
    envs = gym.make_vec(
        pvf_gym.ENV_ID, num_envs=2, vectorization_mode=vectorization_mode,
        render_mode="rgb_array", width=64, height=48, **extra,
    )  # fmt: skip
    try:
        assert envs.spec is not None
        recreated = gym.make_vec(envs.spec)
        try:
            assert envs.spec == recreated.spec and envs.num_envs == recreated.num_envs
            assert type(envs) is type(recreated)
            assert envs.observation_space == recreated.observation_space
            assert envs.single_observation_space == recreated.single_observation_space
            assert envs.action_space == recreated.action_space
            assert envs.single_action_space == recreated.single_action_space
            assert envs.render_mode == recreated.render_mode == "rgb_array"
        finally:
            recreated.close()
        envs.reset(seed=0)
        frames = envs.render()
        assert len(frames) == 2
        assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    finally:
        envs.close()


def test_native_frames_equal_the_single_envs() -> None:
    native = _native(2, render_mode="rgb_array", width=64, height=48)
    native.reset(seed=4)
    native.step(np.full((2, 3), 0.5, np.float32))
    single = gym.make(pvf_gym.ENV_ID, render_mode="rgb_array", width=64, height=48)
    single.reset(seed=5)
    single.step(np.full(3, 0.5, np.float32))
    assert np.array_equal(native.render()[1], single.render())
    with pytest.raises(ValueError, match="render_mode='human'"):
        CupboardVectorEnv(num_envs=1, render_mode="human")


def test_the_vector_env_touches_no_private_member_of_another_object() -> None:
    """The step core and the vector env use only public members of the single env."""
    import ast
    from pathlib import Path

    import pvf_gym.envs.core as core_module

    for module in (core_module, __import__("pvf_gym.envs.vector", fromlist=["x"])):
        tree = ast.parse(Path(module.__file__).read_text())
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
            ):
                raise AssertionError(f"{module.__name__}:{node.lineno} reads .{node.attr}")
