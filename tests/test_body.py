"""The human body between a policy and the wrist (agents.body).

* The force on the wrist is the person's arm (agents.person.arm_force) for the commanded
  plan, and by hand: K_h (x_plan − x) − D_h ẋ below the comfort force, saturated above it,
  the plan's offset moving toward reach · a by dt/τ of the way per step (τ = 0.1 s).
* The policy sees the env's observation one reaction delay late (the first one until then).
* The body's parameters are the person model's, by name; a bad name or value is refused.
* The operator that acts in the benchmark (BodyOperator) is the wrapper's body step for
  step, and it refuses a scene it was not trained on.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.body import NOISE_STREAM, REACH, BodyOperator, HumanBody, scene_file
from agents.person import PersonParams, agreement_with, arm_force
from pvf_gym.benchmark.operator import bind_operator
from pvf_gym.conventions import OBS_FORCE, OBS_VELOCITY, OBS_WRIST


class Recorder(gym.Wrapper[Any, Any, Any, Any]):
    """Keeps the env's undelayed observations and the actions it received."""

    def reset(self, **kwargs: Any) -> Any:
        obs, info = self.env.reset(**kwargs)
        self.obs, self.actions = [obs], []
        return obs, info

    def step(self, action: Any) -> Any:
        self.actions.append(np.array(action))
        out = self.env.step(action)
        self.obs.append(out[0])
        return out


def body_env(mode: str = "none", **params: float) -> tuple[HumanBody, Recorder]:
    rec = Recorder(gym.make(pvf_gym.ENV_ID))
    return HumanBody(rec, modes=[mode], **params), rec


def test_force_is_the_persons_arm_for_the_plan() -> None:
    """info["arm_force"] is arm_force(params, x_seen + reach·a, 0, x, ẋ, felt, û·ĥ, noise)."""
    body, rec = body_env("single", arm_stiffness=700.0, signal_noise=0.1, delay=0.1)
    p = body.params
    body.reset(seed=5, options={"task": "upper"})
    normal = np.random.default_rng([5, NOISE_STREAM])
    command = np.array([0.3, -0.2, 0.5])
    seen_obs = [rec.obs[0]]
    for k in range(12):
        seen = seen_obs[max(0, k - 5)].astype(np.float64)
        now = rec.obs[-1].astype(np.float64)
        # the offset approaches reach·a by dt/τ = 0.02/0.1 of the way per step
        plan = seen[OBS_WRIST] + REACH * command * (1.0 - 0.8 ** (k + 1))
        felt = seen[OBS_FORCE] * rec.unwrapped.max_force
        expected = arm_force(p, plan, np.zeros(3), now[OBS_WRIST], now[OBS_VELOCITY], felt,
                             agreement_with(felt, plan - seen[OBS_WRIST]),
                             normal.standard_normal(3))  # fmt: skip
        _, _, _, _, info = body.step(command)
        seen_obs.append(rec.obs[-1])
        np.testing.assert_allclose(info["arm_force"], expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rec.actions[-1], expected / rec.unwrapped.max_force, atol=1e-6)
    assert np.linalg.norm(felt) > 0, "the assistance force was felt (co-contraction exercised)"


def test_force_by_hand_spring_damper_and_comfort_saturation() -> None:
    """No noise, no assistance: F = K (x_seen + reach·a − x) − D ẋ, then ‖F‖ ≤ comfort force."""
    body, rec = body_env("none", arm_stiffness=400.0, arm_damping_ratio=0.5, signal_noise=0.0,
                         comfort_force=20.0, delay=0.1)  # fmt: skip
    body.reset(seed=1, options={"task": "lower"})
    d_h = 2 * 0.5 * np.sqrt(400.0 * 1.5)  # 2 ζ √(K m), m = 1.5 kg
    small = np.array([0.1, 0.0, -0.1])  # 4 N per axis at rest: below the comfort force
    for k in range(8):
        seen = rec.obs[max(0, len(rec.obs) - 1 - 5)]
        x, v = rec.obs[-1][OBS_WRIST], rec.obs[-1][OBS_VELOCITY]
        offset = 0.1 * small * (1.0 - 0.8 ** (k + 1))
        hand = 400.0 * (seen[OBS_WRIST] + offset - x) - d_h * v
        _, _, _, _, info = body.step(small)
        np.testing.assert_allclose(info["arm_force"], hand, rtol=1e-5, atol=1e-5)
        assert np.linalg.norm(hand) < 20.0
    for _ in range(10):
        _, _, _, _, info = body.step(np.ones(3))  # asks for ~70 N
    assert np.linalg.norm(info["arm_force"]) == pytest.approx(20.0)


def test_policy_sees_one_reaction_delay_late() -> None:
    body, rec = body_env("none", delay=0.12)  # 6 steps of 20 ms
    assert body.body.delay_steps == 6
    first, _ = body.reset(seed=3)
    np.testing.assert_array_equal(first, rec.obs[0])
    for k in range(1, 15):
        seen, *_ = body.step(np.array([0.5, 0.0, 0.2]))
        np.testing.assert_array_equal(seen, rec.obs[max(0, k - 6)])
    assert not np.array_equal(rec.obs[-1], rec.obs[-7])


def test_parameters_are_the_persons_by_name() -> None:
    body, _ = body_env(arm_stiffness=650.0, comfort_force=22.0)
    assert body.person_params == {**PersonParams().__dict__, "arm_stiffness": 650.0,
                                  "comfort_force": 22.0}  # fmt: skip
    with pytest.raises(ValueError, match="unknown person parameter 'stiffness'"):
        body_env(stiffness=650.0)
    with pytest.raises(ValueError, match=r"arm_stiffness=5000.0 is out of its range \[200, 1000\]"):
        body_env(arm_stiffness=5000.0)


class LinearPolicy:
    """A deterministic policy: the plan toward the seen goal, scaled."""

    name = "linear"
    metadata: dict[str, Any] = {}

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(4.0 * obs[9:12] + 0.2 * obs[12:15], -1, 1).astype(np.float32)


def test_the_benchmarks_operator_is_the_wrappers_body() -> None:
    body, rec = body_env("multi", signal_noise=0.08)
    policy = LinearPolicy()
    seen, _ = body.reset(seed=9, options={"task": "upper"})
    forces = []
    for _ in range(40):
        seen, *_ = body.step(policy.predict(seen))
        forces.append(rec.actions[-1])
    env = gym.make(pvf_gym.ENV_ID, assistance="multi")
    op = BodyOperator(policy, body.params, REACH, [scene_file(env.unwrapped.scene)],
                      float(env.unwrapped.max_force))  # fmt: skip
    bind_operator(op, env)
    obs, info = env.reset(seed=9, options={"task": "upper"})
    op.reset(seed=9)
    for k in range(40):
        action = op(obs, info)
        np.testing.assert_array_equal(action, forces[k])
        obs, _, _, _, info = env.step(action)


def test_operator_refuses_a_scene_it_was_not_trained_on() -> None:
    env = gym.make("pvf_gym/Fork-v0")
    op = BodyOperator(LinearPolicy(), PersonParams(), REACH, ["cupboard.xml"], 40.0)
    with pytest.raises(ValueError, match=r"not on 'fork_cupboard.xml' \(an untrained scene\)"):
        bind_operator(op, env)


def test_batch_rows_act_as_the_same_episodes_alone() -> None:
    """act_batch row k (its own body, seed and noise) is what a lone operator does for copy k,
    through a partial reset of the even rows."""
    params = PersonParams(signal_noise=0.1)
    envs = [gym.make(pvf_gym.ENV_ID, assistance="multi") for _ in range(3)]
    files = [scene_file(envs[0].unwrapped.scene)]
    batched = BodyOperator(LinearPolicy(), params, REACH, files, 40.0)
    bind_operator(batched, envs[0])
    seeds = [4, 5, 6]
    firsts = [env.reset(seed=s, options={"task": "upper"}) for env, s in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in firsts])
    batched.reset_batch(seeds, np.ones(3, dtype=np.bool_))
    actions = []
    for t in range(30):
        if t == 15:
            for k in (0, 2):
                obs[k] = envs[k].reset(seed=seeds[k] + 10, options={"task": "lower"})[0]
            batched.reset_batch([s + 10 for s in seeds], np.array([True, False, True]))
        a = batched.act_batch(obs, {})
        actions.append(a)
        for k, env in enumerate(envs):
            obs[k] = env.step(a[k])[0]
    for k in range(3):
        env = gym.make(pvf_gym.ENV_ID, assistance="multi")
        alone = BodyOperator(LinearPolicy(), params, REACH, files, 40.0)
        bind_operator(alone, env)
        o, info = env.reset(seed=seeds[k], options={"task": "upper"})
        alone.reset(seeds[k])
        for t in range(30):
            if t == 15 and k != 1:
                o, info = env.reset(seed=seeds[k] + 10, options={"task": "lower"})
                alone.reset(seeds[k] + 10)
            a = alone(o, info)
            np.testing.assert_array_equal(a, actions[t][k])
            o, _, _, _, info = env.step(a)
