"""Assistance methods in the env: info["guide_weights"], a Python method, copies, passivity."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym.assist import MethodInputs
from pvf_gym.stability import TrialConfig, make_specs, run_trial

PUSH = np.array([0.4, 0.3, 0.2], np.float32)


class PyPaper:
    """The paper's eq. (21)-(22) written as a user's Python method, with a tick counter."""

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = scale
        self.ticks = 0

    def reset(self, n_guides: int) -> None:
        self.ticks = 0

    def __call__(self, inputs: MethodInputs) -> tuple[np.ndarray, np.ndarray]:
        self.ticks += 1
        g = np.exp(-0.5 * (inputs.maha_sq - inputs.maha_sq.min()))
        p = g / g.sum()
        return p, self.scale * p


def _run(env: gym.Env, steps: int, seed: int = 3) -> list[dict]:
    env.reset(seed=seed)
    return [env.step(PUSH)[4] for _ in range(steps)]


@pytest.mark.parametrize("mode", ["none", "single", "multi"])
def test_guide_weights_in_every_mode(mode: str) -> None:
    env = gym.make(pvf_gym.ENV_ID, assistance=mode, task="upper")
    _, info = env.reset(seed=0)
    infos = [info, *_run(env, 5)]
    guide = env.unwrapped.tasks.index("upper")
    for info in infos:
        w = info["guide_weights"]
        assert w.shape == (len(env.unwrapped.guide_names),)
        if mode == "multi":
            np.testing.assert_array_equal(w, info["guide_probabilities"])  # paper: w = p
        elif mode == "single":
            np.testing.assert_array_equal(w, np.eye(len(w))[guide])
        else:
            np.testing.assert_array_equal(w, 0.0)


def test_a_python_method_runs_the_python_loop_and_matches_the_builtin() -> None:
    builtin = gym.make(pvf_gym.ENV_ID, task="upper")
    python = gym.make(pvf_gym.ENV_ID, task="upper", assistance_method="tests.test_assist_env:PyPaper")
    assert not python.unwrapped.controller.compiled and python.unwrapped._compiled_guides is None
    for a, b in zip(_run(builtin, 15), _run(python, 15), strict=True):
        np.testing.assert_allclose(a["ee_position"], b["ee_position"], atol=1e-9)
        np.testing.assert_allclose(a["guide_weights"], b["guide_weights"], atol=1e-9)
    # Its kwargs come from assistance_params: weights scaled, q untouched.
    half = gym.make(pvf_gym.ENV_ID, task="upper", assistance_method="tests.test_assist_env:PyPaper",
                    assistance_params={"scale": 0.5})  # fmt: skip
    _, info = half.reset(seed=3)
    np.testing.assert_allclose(info["guide_weights"], 0.5 * info["guide_probabilities"])


def test_deepcopy_carries_a_methods_state() -> None:
    for method in ("hard", "blend", "escape", "tests.test_assist_env:PyPaper"):
        env = gym.make(pvf_gym.ENV_ID, task="lower", assistance_method=method, energy_tank=True)
        _run(env, 8)
        twin = copy.deepcopy(env)
        ctrl = env.unwrapped.controller
        np.testing.assert_array_equal(twin.unwrapped.controller.state.method_state, ctrl.state.method_state)
        if ctrl.method.python is not None:
            assert twin.unwrapped.controller.method.python.ticks == ctrl.method.python.ticks > 0
            assert twin.unwrapped.controller.method.python is not ctrl.method.python
        for _ in range(5):
            a, b = env.step(PUSH)[4], twin.step(PUSH)[4]
            np.testing.assert_array_equal(a["guide_weights"], b["guide_weights"])
            np.testing.assert_array_equal(a["ee_position"], b["ee_position"])


def test_bad_method_kwargs_are_refused_at_make() -> None:
    with pytest.raises(ValueError, match="unknown assistance_method 'best'; valid: paper"):
        gym.make(pvf_gym.ENV_ID, assistance_method="best")
    with pytest.raises(ValueError, match=r"unknown assistance_params \['beta2'\].*valid: beta"):
        gym.make(pvf_gym.ENV_ID, assistance_method="blend", assistance_params={"beta2": 1.0})


@pytest.mark.parametrize(
    ("method", "guides", "exercised"),
    [("paper", None, None), ("hard", None, None), ("escape", None, "removal_work"),
     ("blend", None, "weight_injection"), ("confidence", "spline", "weight_injection")],
)  # fmt: skip
def test_every_method_is_passive_with_the_tank(method: str, guides: str | None, exercised: str | None) -> None:
    # Hands off, 1 s from a start between the guides (trial 5 of seed 5): H + T never rises
    # beyond the integration tolerance, while the method changes its weights (and escape
    # removes tangent force) enough to matter. On the shipped guides paper's and hard's
    # weights settle at the first tick, so for them this checks the passive rest.
    cfg = TrialConfig(energy_tank=True, seconds=1.0, qvel_scale=0.3, assistance_method=method,
                      guides=guides)  # fmt: skip
    res = run_trial(make_specs(6, seed=5, config=cfg)[5])
    full = res["candidates"]["full"]
    assert full["violating_steps"] == 0, (method, full["rises"][:3])
    assert res["earned_tank_violating_steps"] == 0
    assert res["tank_weight_energy_mismatch"] < 1e-9
    if exercised is not None:
        assert abs(res["work"][exercised]) > 1e-3


def test_the_native_vector_env_runs_a_builtin_method_as_single_envs_do() -> None:
    from pvf_gym.envs.vector import CupboardVectorEnv

    kwargs = {"task": "upper", "assistance_method": "blend", "energy_tank": True}
    vec = CupboardVectorEnv(num_envs=2, **kwargs)
    singles = [gym.make(pvf_gym.ENV_ID, **kwargs).unwrapped for _ in range(2)]
    vec.reset(seed=4)
    for i, env in enumerate(singles):
        env.reset(seed=4 + i)
    for _ in range(6):
        _, _, _, _, infos = vec.step(np.stack([PUSH, -PUSH]))
        for i, env in enumerate(singles):
            info = env.step(PUSH if i == 0 else -PUSH)[4]
            np.testing.assert_array_equal(infos["guide_weights"][i], info["guide_weights"])
            np.testing.assert_array_equal(infos["guide_probabilities"][i], info["guide_probabilities"])
    with pytest.raises(ValueError, match="needs a built-in assistance method"):
        CupboardVectorEnv(num_envs=1, assistance_method="tests.test_assist_env:PyPaper")
