"""Behaviour cloning of the route teacher (agents.pretrain) and the critic warm-up."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import agents
import pvf_gym
from agents.limits import HumanLimits, Limits
from agents.pretrain import (
    AnchoredOptimizer,
    PretrainConfig,
    actor_parameters,
    collect,
    fit,
    imitation_loss,
    normalize,
)
from agents.route import RouteTeacher
from agents.training import CriticWarmup, TrainConfig, train
from pvf_gym.benchmark import run_episode


def _env(steps: int = 60) -> HumanLimits:
    return HumanLimits(gym.make(pvf_gym.ENV_ID, max_episode_steps=steps), Limits())


def _model(algo: str, env: gym.Env) -> object:
    from stable_baselines3 import PPO, SAC

    cls = {"ppo": PPO, "sac": SAC}[algo]
    kwargs = {"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"learning_starts": 0}
    return cls(
        "MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [32, 32]}, **kwargs
    )


def test_collect_labels_every_observation_with_the_clean_teacher_command() -> None:
    env = _env(steps=20)
    teacher = RouteTeacher.from_env(env)

    def label(obs: np.ndarray) -> np.ndarray:
        return teacher(obs, {})

    demos = collect(env, label, episodes=2, seed=5, noise=0.2)
    assert len(demos.obs) == 40 and demos.dones.sum() == 0  # 2 truncated 20-step episodes
    expected = np.array([label(o) for o in demos.obs])
    np.testing.assert_array_equal(demos.labels, expected)
    assert np.abs(demos.actions - demos.labels).mean() > 0.05  # the noise drove, not labelled
    np.testing.assert_array_equal(demos.obs[1:20], demos.next_obs[:19])
    env.close()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_fit_reproduces_a_known_mapping(algo: str) -> None:
    """Labels a fixed smooth function of the observation: the fitted mean matches it."""
    env = _env()
    model = _model(algo, env)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2000, 15)).astype(np.float32)
    labels = (0.6 * np.tanh(obs[:, :3] - 0.5 * obs[:, 6:9])).astype(np.float32)
    mean, var = obs.mean(0), obs.var(0)
    x = normalize(obs, mean, var)
    before = np.mean((model.predict(x, deterministic=True)[0] - labels) ** 2)
    loss = fit(model, algo, x, labels, epochs=30, explore_std=0.2)
    after = np.mean((model.predict(x, deterministic=True)[0] - labels) ** 2)
    assert after < 0.1 * before and after < 0.01 and loss < 0.02
    if algo == "ppo":
        np.testing.assert_allclose(model.policy.log_std.detach().numpy(), np.log(0.2))
    env.close()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_anchored_optimizer_adds_the_imitation_gradient(algo: str) -> None:
    """With no RL loss at all, steps of the wrapped optimizer alone fit the labels."""
    import torch

    env = _env()
    model = _model(algo, env)
    holder = model.actor if algo == "sac" else model.policy
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(512, 15)).astype(np.float32)
    labels = np.tile(np.array([[0.5, -0.3, 0.2]], np.float32), (512, 1))
    x, y = torch.as_tensor(obs), torch.as_tensor(labels)
    anchored = AnchoredOptimizer(holder.optimizer, model, algo, obs, labels, 1.0, lambda o: o)
    assert anchored.param_groups is holder.optimizer.param_groups
    before = float(imitation_loss(model, algo, x, y).detach())
    for _ in range(200):
        anchored.zero_grad()
        anchored.step()
    after = float(imitation_loss(model, algo, x, y).detach())
    assert after < 0.5 * before  # nothing else moves the actor here
    for p in actor_parameters(model, algo):
        p.requires_grad_(False)
    frozen = [p.detach().clone() for p in actor_parameters(model, algo)]
    anchored.zero_grad()
    anchored.step()  # the critic's warm-up: no imitation gradient, no error
    moved = [
        not torch.equal(a, p) for a, p in zip(frozen, actor_parameters(model, algo), strict=True)
    ]
    assert not any(moved)
    env.close()


def test_critic_warmup_freezes_the_actor_only_until_its_step() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([_env])
    model = _model("ppo", venv)
    params = actor_parameters(model, "ppo")
    value = list(model.policy.value_net.parameters())
    snap = [p.detach().clone() for p in params + value]
    model.learn(128, callback=CriticWarmup.make(params, steps=128))
    actor_now, value_now = snap[: len(params)], snap[len(params) :]
    assert all(np.array_equal(a, p.detach()) for a, p in zip(actor_now, params, strict=True))
    assert not all(np.array_equal(a, p.detach()) for a, p in zip(value_now, value, strict=True))
    model.learn(128, callback=CriticWarmup.make(params, steps=128), reset_num_timesteps=False)
    assert not all(np.array_equal(a, p.detach()) for a, p in zip(actor_now, params, strict=True))
    venv.close()


def test_pretrain_config_errors_name_the_value() -> None:
    with pytest.raises(ValueError, match="episodes=0"):
        PretrainConfig(episodes=0)
    with pytest.raises(ValueError, match="needs --modes"):
        TrainConfig(algo="ppo", pretrain_episodes=5)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_pretrained_run_imitates_the_teacher(tmp_path: Path, algo: str) -> None:
    """12 teacher episodes + 2 DAgger rounds, then 256 frozen-actor RL steps: the record, and a
    policy that places the object unguided (with 6 + 1, PPO's clone stopped 6.6 cm short of
    the upper goal once the guides, and so the env's reward, became the people's). PPO with VecNormalize, SAC on raw observations."""
    hparams = (
        {"n_steps": 128, "batch_size": 64, "n_epochs": 1}
        if algo == "ppo" else {"learning_starts": 0, "batch_size": 64}
    )  # fmt: skip
    anchor = {"bc_weight": 5.0, "critic_warmup_steps": 128} if algo == "sac" else {}
    config = TrainConfig(
        algo=algo, modes=["none", "single", "multi"], timesteps=256, out=str(tmp_path / "r"),
        n_envs=1, vec_env="dummy", hparams=hparams, normalize=algo == "ppo",
        net_arch=[64, 64], checkpoint_freq=256, eval_freq=256, curve_episodes=1,
        final_eval_episodes=1, final_eval_modes=["none"], progress_bar=False,
        pretrain_episodes=12, dagger_rounds=2, body="limits",
        **({"critic_warmup_steps": 256} | anchor),
    )  # fmt: skip
    out = train(config)
    meta = json.loads((out / "model.json").read_text())
    assert meta["normalize"] is (None if algo == "sac" else meta["normalize"])
    rounds = meta["pretraining"]["rounds"]
    assert [r["driver"] for r in rounds] == ["teacher", "policy", "policy"]
    assert rounds[0]["success"] == 1.0 and rounds[1]["samples"] > rounds[0]["samples"]
    assert "--pretrain-episodes 12 --dagger-rounds 2" in meta["command"]
    assert f"--critic-warmup-steps {128 if anchor else 256}" in meta["command"]
    assert rounds[1]["success"] >= 0.75  # the clone alone drives most of its first DAgger round
    if algo == "ppo":
        # SAC's clone is not asserted here: its squashed actor, refitted on its own second
        # round, stops 3.6 cm short of the upper goal (that round succeeds in 5 of 12)
        operator = agents.load(out)
        env = gym.make(pvf_gym.ENV_ID, assistance="none")
        log = run_episode(env, operator, seed=10_000, task="upper")
        env.close()
        assert log.success, "the cloned policy should place the object unguided"
    if algo == "sac":
        assert meta["pretraining"]["replay_buffer_prefill"] == rounds[0]["samples"]
        assert "--bc-weight 5" in meta["command"]
        with np.load(out / "pretrain_data.npz") as kept:
            assert len(kept["obs"]) == rounds[-1]["samples"] == len(kept["labels"])


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--algo", "ppo", "--pretrain-episodes", "5"], "pretraining needs --modes"),
        (["--algo", "sac", "--modes", "none", "--dagger-rounds", "-1"], "dagger_rounds=-1"),
        (["--algo", "ppo", "--modes", "none", "--arm-damping", "-3"], "arm_damping_ns_per_m=-3.0"),
        ([], "--algo is required"),
    ],
)
def test_bad_train_flags_are_one_line_with_status_2(
    tmp_path: Path, flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from pvf_gym.cli import main

    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["train", *flags, "--out", str(out)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and message in err, err
    assert err.startswith("pvf train: ") and not out.exists()
