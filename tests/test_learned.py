"""The learned arbitration: its weights by hand, compiled == numpy reference, the kernel ==
the reference tick, numpy inference == SB3's predict, the operator rate, passivity with the
tank, missing or wrong weights, and ``pvf train-method`` end to end."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from pvf_gym import assist
from pvf_gym.assist import compiled, learned, paper
from pvf_gym.assist.base import LEARNED
from pvf_gym.assist.reference import reference_weigh
from pvf_gym.cli import main
from tests.test_assist import _tick_both

DT = 0.002


class _Spaces(gym.Env):
    """Only the spaces of the arbitration MDP, to build a PPO policy of the right shape."""

    def __init__(self, n_obs: int = learned.N_OBS) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (learned.N_ACTION,), np.float32)


def _policy_zip(path: Path, n_obs: int = learned.N_OBS, seed: int = 0) -> tuple[Path, object]:
    """A PPO policy with random weights (large enough that θ leaves 0), saved as a zip."""
    import torch
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", _Spaces(n_obs), seed=seed, device="cpu",
                policy_kwargs={"net_arch": [16, 16]})  # fmt: skip
    with torch.no_grad():
        for p in model.policy.action_net.parameters():
            p.mul_(400.0)
    model.save(path)
    return path, model


@pytest.fixture(scope="module")
def policy(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    return _policy_zip(tmp_path_factory.mktemp("learned") / "arbitration.zip")


def _inputs(rng: np.random.Generator, n: int, t: int) -> tuple:
    maha, eps_sq = rng.uniform(0, 8, n), rng.uniform(0, 0.01, n)
    phases = np.clip(t / 40 + rng.uniform(-0.05, 0.05, n), 0, 1)
    s_dot, jac_vm = rng.normal(size=n) * 0.3, rng.normal(size=(n, 3))
    xd, x_r = rng.normal(size=3) * 0.2, rng.normal(size=3) * 0.3
    f_h = rng.normal(size=3) * 15.0 * (t % 5 != 0)
    return maha, eps_sq, phases, s_dot, jac_vm, xd, x_r, f_h


# --------------------------------------------------------------- by hand
def test_theta_zero_is_the_paper_and_theta_moves_the_logits_by_the_cues() -> None:
    choice = assist.resolve("learned", {"drive": "external"})
    params, state = choice.pack(np.ones(2), operator_ticks=1), np.zeros(learned.STATE_SIZE)
    maha, eps_sq = np.array([1.0, 3.0]), np.array([0.02**2, 0.01**2])
    tangents = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    f_h, xd = np.array([0.0, 10.0, 0.0]), np.array([0.1, 0.0, 0.0])
    args = (maha, eps_sq, np.array([0.2, 0.4]), np.array([0.5, -0.1]), tangents, xd, np.zeros(3), f_h)
    q, w = learned.reference(*args, params, state, True, DT)  # the reset's tick: θ = 0
    np.testing.assert_allclose(q, paper.probabilities(maha), rtol=1e-14)
    np.testing.assert_allclose(w, q, rtol=1e-14)
    theta = np.array([0.1, 0.3, -0.2, 0.05, 0.4, -0.25])
    learned.set_input(state, theta)
    q, w = learned.reference(*args, params, state, False, DT)
    # Cues by hand: −distance in cm, cos(F_h, tangent), cos(ẋ, tangent), ṡ, s.
    cue = np.array([[-2.0, 0.0, 1.0, 0.5, 0.2], [-1.0, 1.0, 0.0, -0.1, 0.4]])
    logit = -0.5 * np.array([0.0, 2.0]) + 5.0 * cue @ theta[:5]
    expect = np.exp(logit) / np.exp(logit).sum()
    np.testing.assert_allclose(q, expect, rtol=1e-12)
    np.testing.assert_allclose(w, 0.75 * expect, rtol=1e-12)  # α = 1 − 0.25


# --------------------------------------------------------------- compiled == numpy
@pytest.mark.parametrize("drive", ["policy", "external"])
@pytest.mark.parametrize("n", [1, 2, 5])
def test_compiled_learned_equals_its_numpy_reference(policy: tuple, drive: str, n: int) -> None:
    rng = np.random.default_rng(n)
    choice = assist.resolve("learned", {"weights": str(policy[0]), "drive": drive})
    params = choice.pack(np.ones(n), operator_ticks=3)
    fast, ref = np.zeros(choice.state_size(n)), np.zeros(choice.state_size(n))
    held = []
    for t in range(40):
        theta = rng.uniform(-1.2, 1.2, learned.N_ACTION)
        learned.set_input(fast, theta)
        learned.set_input(ref, theta)
        args = _inputs(rng, n, t)
        q, w = np.zeros(n), np.zeros(n)
        compiled.weigh(LEARNED, params, fast, t == 0, DT, args[0], args[1], args[2], args[5],
                       args[6], args[7], args[3], args[4], q, w)  # fmt: skip
        q_ref, w_ref = reference_weigh(LEARNED, params, ref, t == 0, DT, args[0], args[1], args[2],
                                       args[5], args[6], args[7], args[3], args[4])  # fmt: skip
        np.testing.assert_allclose(q, q_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(w, w_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
        assert q.sum() == pytest.approx(1.0, abs=1e-12) and (w >= 0).all() and (w <= q + 1e-15).all()
        held.append(fast[learned.S_THETA : learned.S_INPUT].copy())
    held = np.array(held)
    if drive == "policy":
        # θ is chosen at the first tick of each operator step (ticks 1, 4, 7, ...) and held.
        changed = [t for t in range(1, 40) if not np.array_equal(held[t], held[t - 1])]
        assert changed and set(changed) <= set(range(1, 40, 3)), changed
        np.testing.assert_array_equal(held[0], 0.0)
        assert np.abs(held).max() <= 1.0 and np.abs(held).max() > 0.1


@pytest.mark.parametrize(("n", "tank"), [(1, None), (2, 1.0), (3, 0.06), (5, 2.0)])
def test_kernel_equals_the_reference_tick_with_learned(policy: tuple, n: int, tank: float | None) -> None:
    ctrl = _tick_both("learned", n, seed=n * 7 + 7, tank=tank, params={"weights": str(policy[0])})
    assert ctrl.probabilities.sum() == pytest.approx(1.0) and (ctrl.weights >= 0).all()


def test_numpy_inference_equals_sb3_predict(policy: tuple) -> None:
    path, model = policy
    params = assist.resolve("learned", {"weights": str(path)}).pack(np.ones(2))
    rng = np.random.default_rng(5)
    obs = rng.normal(size=(64, learned.N_OBS)) * np.r_[np.full(11, 0.5), np.full(14, 2.0)]
    ours = np.array([learned.policy_action(*learned.unpack_policy(params), o) for o in obs])
    theirs, _ = model.predict(obs.astype(np.float32), deterministic=True)
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
    assert (np.abs(theirs) == 1.0).any() and (np.abs(theirs) < 1.0).any()  # clipping exercised
    # The compiled step, at the first tick of an operator step, takes the same θ.
    state = np.zeros(learned.STATE_SIZE)
    for o, expect in zip(obs[:8], theirs[:8], strict=True):
        state[learned.S_TICK], state[learned.S_OBS :] = 1.0, o
        args = _inputs(rng, 2, 3)
        compiled.weigh(LEARNED, params, state, False, DT, args[0], args[1], args[2], args[5],
                       args[6], args[7], args[3], args[4], np.zeros(2), np.zeros(2))  # fmt: skip
        np.testing.assert_allclose(state[learned.S_THETA : learned.S_INPUT], expect, atol=1e-6)


# --------------------------------------------------------------- env, passivity
def test_learned_in_the_env_is_passive_with_the_tank(policy: tuple) -> None:
    from pvf_gym import stability as st

    cfg = st.TrialConfig(seconds=0.6, energy_tank=True, qvel_scale=0.3,
                         assistance_method="learned", assistance_params={"weights": str(policy[0])})  # fmt: skip
    trials = st.run_trials(st.make_specs(3, 29, cfg), workers=1)
    assert [t["index"] for t in trials if t["candidates"]["full"]["violation"]] == []
    # The tank is what holds it: the weights it asks for do change during the trials.
    env = gym.make("pvf_gym/Cupboard-v0", assistance="multi", assistance_method="learned",
                   assistance_params={"weights": str(policy[0])})  # fmt: skip
    env.reset(seed=1)
    seen = [env.step(np.array([5.0, 0.0, 0.0], np.float32))[4]["guide_weights"] for _ in range(30)]
    assert np.ptp(np.array(seen), axis=0).max() > 1e-3
    env.close()


# --------------------------------------------------------------- errors
def test_missing_or_wrong_weights_are_one_line_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(learned, "WEIGHTS_ASSET", "methods/learned/absent.zip")
    with pytest.raises(ValueError, match=r"no trained weights shipped .*pvf train-method") as err:
        assist.resolve("learned")
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match=r"weights='/no/such.zip': no such file"):
        assist.resolve("learned", {"weights": "/no/such.zip"})
    wrong, _ = _policy_zip(tmp_path / "wrong.zip", n_obs=7)
    with pytest.raises(ValueError, match=r"wrong.zip: the policy maps 7 observations to 6 actions; .* 25 to 6"):
        assist.resolve("learned", {"weights": str(wrong)})
    with pytest.raises(ValueError, match=r"drive='teacher'; valid: policy, external"):
        assist.resolve("learned", {"drive": "teacher"})


def test_the_shipped_weights_load() -> None:
    choice = assist.resolve("learned")
    assert choice.pack(np.ones(3), operator_ticks=10)[learned.P_TICKS] == 10.0


# --------------------------------------------------------------- pvf train-method
@pytest.mark.parametrize(
    ("flags", "match"),
    [(["--timesteps", "0"], "--timesteps: 0 must be an integer >= 1"),
     (["--wall-limit", "6000"], "--wall-limit: 6000 must lie in (0, 5400]"),
     (["--scene-seeds", "3-1"], "--scene-seeds '3-1'"),
     (["--n-goals", "9"], "--n-goals 9: must lie in [2, 5]"),
     (["--seed", "x"], "argument --seed: invalid int value")],
)  # fmt: skip
def test_train_method_bad_flags_are_one_line_exit_2(
    flags: list[str], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["train-method", *flags])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.splitlines()) == 1 and match in err, err


def test_train_method_tiny_run_round_trips(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PVF_GYM_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "run"
    assert main(["train-method", "--timesteps", "256", "--n-envs", "2", "--scene-seeds", "0",
                 "--n-goals", "2", "--out", str(out)]) == 0  # fmt: skip
    record = json.loads((out / "record.json").read_text())
    assert record["timesteps_done"] == 256 and record["stopped"] == "timesteps"
    assert record["config"]["scene_seeds"] == [0] and record["curve"][-1]["timesteps"] == 256
    assert record["provenance"]["torch_threads"] >= 1 and record["provenance"]["commit"]
    from stable_baselines3 import PPO

    model = PPO.load(out / "arbitration.zip", device="cpu")
    params = assist.resolve("learned", {"weights": str(out / "arbitration.zip")}).pack(np.ones(2))
    obs = np.random.default_rng(0).normal(size=(16, learned.N_OBS))
    ours = np.array([learned.policy_action(*learned.unpack_policy(params), o) for o in obs])
    np.testing.assert_allclose(ours, model.predict(obs.astype(np.float32), deterministic=True)[0], atol=1e-6)
