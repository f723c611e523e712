"""Train operators on ``pvf_gym/Cupboard-v0`` with stable-baselines3 (PPO or SAC).

The logic behind ``pvf train``; the CLI only parses arguments into a :class:`TrainConfig`.

A run folder (``--out DIR``) holds::

    run.json                  the configuration, written first (``--resume`` reads it)
    checkpoints/ckpt_<N>_steps.zip          periodic model checkpoints (N = timesteps)
    checkpoints/ckpt_vecnormalize_<N>_steps.pkl   VecNormalize statistics, if used
    checkpoints/ckpt_replay_buffer_<N>_steps.pkl  SAC's replay buffer
    best/best_model.zip       the evaluation callback's best model (by mean return)
    eval/evaluations.npz      the evaluation callback's history
    tb/                       TensorBoard logs (``tensorboard --logdir DIR/tb``)
    model.zip, model.json     the final model and its record (see :mod:`agents.trained`)
    vecnormalize.npz          the observation statistics the final model expects

``model.json`` records the exact ``pvf train`` command, seed, every choice made (env
kwargs, episode length, network, hyperparameters, normalisation), library versions, each
segment's commit, torch threads and cores (:func:`agents.training_config.provenance`), the
wall time and a final evaluation on a fixed set of seeded episodes per task and
assistance mode, so a shipped model can be reproduced and checked.

Why the pieces are as they are:

* **Threads.** The machine has 2 cores shared by several jobs; torch and BLAS each use
  one thread per process, or the learner and the env workers fight over cores.
* **VecNormalize.** PPO learns markedly better with normalised observations and
  returns; the observation statistics are frozen into ``vecnormalize.npz`` (plain arrays,
  no pickle) and the loaded operator applies them, so acting is identical to evaluation.
* **Resume.** ``--resume DIR`` reloads the latest checkpoint (and its VecNormalize
  statistics and replay buffer) and continues with ``reset_num_timesteps=False``, so the
  timestep count, TensorBoard curves and checkpoint names carry on where they stopped.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.body import HumanBody, body_params
from agents.limits import (
    HumanLimits,
    Limits,
)
from agents.pretrain import AnchoredOptimizer, actor_parameters, pretrain
from agents.route import RouteTeacher
from agents.trained import (
    FORMAT_VERSION,
    META_FILE,
    MODEL_FILE,
    NORM_FILE,
    TrainedOperator,
    embodied,
    limited,
    write_json_atomic,
)
from agents.training_config import (
    ALGOS,
    CKPT_PREFIX,
    DEFAULT_HPARAMS,
    DEFAULT_NET,
    EVAL_SEED_BASE,
    RUN_FILE,
    TrainConfig,
    body_meta,
    limits_meta,
    provenance,
    versions,
)
from agents.training_eval import (
    CURVE_FILE,
    ModeCurve,
    curve_point,
    evaluate,
    read_curve,
    summarize,
)
from pvf_gym.files import atomic_write


class _SuccessInfo(gym.Wrapper[Any, Any, Any, Any]):
    """Copy ``info["success"]`` to ``info["is_success"]``, the key SB3's callbacks log."""

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["is_success"] = bool(info["success"])
        return obs, reward, terminated, truncated, info


def pin_threads() -> None:
    """One torch and one BLAS thread here and in the env workers started after this call.

    The environment variables reach the SubprocVecEnv workers (fresh interpreters);
    in this process BLAS is already loaded, so its pools are limited by threadpoolctl.
    """
    import torch
    from threadpoolctl import threadpool_limits

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"
    torch.set_num_threads(1)
    threadpool_limits(1)


def make_env(
    assistance: str,
    env_kwargs: dict[str, Any],
    max_episode_steps: int,
    modes: list[str] | None = None,
    limits: Limits | None = None,
    mode_weights: list[float] | None = None,
) -> gym.Env[Any, Any]:
    """One training env (module level so SubprocVecEnv can pickle the factory).

    With ``modes``, the env is wrapped in :class:`~agents.limits.HumanLimits` (mode and
    task per episode, a person's limits); the wrapper sits inside the time limit, whose
    truncation it passes through.
    """
    import pvf_gym  # noqa: F401  (registers the env in a fresh worker interpreter)

    env = gym.make(
        pvf_gym.ENV_ID, assistance=assistance, max_episode_steps=max_episode_steps, **env_kwargs
    )
    if modes:
        env = HumanLimits(env, limits, modes, mode_weights)
    return _SuccessInfo(env)


def make_body_env(config: TrainConfig, env_id: str) -> gym.Env[Any, Any]:
    """One training env of a ``human`` body run: ``env_id`` in a :class:`~agents.body.HumanBody`.

    The body draws the mode per episode and rewards the human cost; the time limit is
    inside it (module level, so SubprocVecEnv can pickle the factory).
    """
    import pvf_gym  # noqa: F401  (registers the env in a fresh worker interpreter)

    env = gym.make(env_id, max_episode_steps=config.max_episode_steps, **config.env_kwargs)
    body = HumanBody(env, modes=config.modes, mode_weights=config.mode_weights or None,
                     cost=config.human_cost(), reach=config.reach, **config.person)  # fmt: skip
    return _SuccessInfo(body)


def _vec_env(config: TrainConfig, n_envs: int, kind: str) -> Any:
    """``n_envs`` envs in a VecMonitor (episode returns, lengths and success for the logs)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    factory = functools.partial(
        make_env,
        config.assistance,
        config.env_kwargs,
        config.max_episode_steps,
        config.modes,
        config.limits(),
        config.mode_weights,
    )
    fns = [factory] * n_envs
    if config.human:
        scenes = config.env_ids
        fns = [functools.partial(make_body_env, config, scenes[i % len(scenes)])
               for i in range(n_envs)]  # fmt: skip
    if kind == "native":
        from agents.vector import NativeVecEnv

        native = NativeVecEnv(
            n_envs, config.env_kwargs, config.max_episode_steps, config.modes,
            config.limits(), config.mode_weights,
        )  # fmt: skip
        return VecMonitor(native, info_keywords=("is_success",))
    venv = SubprocVecEnv(fns) if kind == "subproc" and n_envs > 1 else DummyVecEnv(fns)
    return VecMonitor(venv, info_keywords=("is_success",))


class WallLimit:
    """Stop learning once the run's wall time reaches ``seconds`` (``--wall-limit``).

    A budget in wall time on a shared machine, where steps per second vary with the other
    load: the run keeps whole rollouts, records the timesteps it reached, and ``--timesteps``
    of that number reproduces it.
    """

    @staticmethod
    def make(seconds: float, start: float) -> Any:
        """The callback; checks the time after every vector step."""
        from stable_baselines3.common.callbacks import BaseCallback

        class _Limit(BaseCallback):
            def _on_step(self) -> bool:
                return time.time() - start < seconds

        return _Limit()


class TqdmProgress:
    """A plain-tqdm progress bar callback (SB3's own needs ``rich``, not a dependency here)."""

    @staticmethod
    def make(total: int, initial: int) -> Any:
        """The callback: a bar from ``initial`` to ``total`` timesteps, updated every step."""
        from stable_baselines3.common.callbacks import BaseCallback
        from tqdm import tqdm

        class _Bar(BaseCallback):
            def _on_training_start(self) -> None:
                self.bar = tqdm(total=total, initial=initial, unit="step", desc="train")

            def _on_step(self) -> bool:
                # The last rollout may overshoot the total (whole rollouts); stop at it.
                self.bar.update(min(self.training_env.num_envs, total - self.bar.n))
                return True

            def _on_training_end(self) -> None:
                self.bar.close()

        return _Bar()


def latest_checkpoint(run_dir: Path) -> tuple[Path, int]:
    """The newest ``checkpoints/ckpt_<N>_steps.zip`` of a run and its timestep count N."""
    found = []
    for path in (run_dir / "checkpoints").glob(f"{CKPT_PREFIX}_*_steps.zip"):
        match = re.fullmatch(rf"{CKPT_PREFIX}_(\d+)_steps\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        raise FileNotFoundError(
            f"no checkpoint {run_dir / 'checkpoints' / (CKPT_PREFIX + '_<N>_steps.zip')} to "
            "resume from; the run stopped before its first checkpoint, start it again"
        )
    steps, path = max(found)
    return path, steps


def read_run_config(run_dir: Path) -> tuple[TrainConfig, dict[str, Any]]:
    """The configuration recorded in ``run_dir/run.json`` and the whole record."""
    path = run_dir / RUN_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: {run_dir} is not a `pvf train` run folder")
    try:
        record = json.loads(path.read_text())
        config = TrainConfig(**record["config"])
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"{path} is not a valid run record: {exc}") from exc
    return config, record


def resume(run_dir: Path, timesteps: int | None = None) -> Path:
    """Continue the interrupted run in ``run_dir`` from its latest checkpoint.

    The run's recorded configuration is used; ``timesteps``, if given, raises the total.
    The timestep count continues from the checkpoint's.
    """
    config, _ = read_run_config(run_dir)
    if timesteps is not None:
        config.timesteps = max(int(timesteps), config.timesteps)
    config.out = str(run_dir)
    return train(config, resume_dir=run_dir)


def train(config: TrainConfig, resume_dir: Path | None = None) -> Path:
    """Train and write the final model; returns the run folder.

    ``resume_dir`` (use :func:`resume`) continues that run from its latest checkpoint.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    pin_threads()
    algo_cls = {"ppo": PPO, "sac": SAC}

    record: dict[str, Any] = {}
    if resume_dir is not None:
        _, record = read_run_config(resume_dir)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    segments: list[dict[str, Any]] = list(record.get("segments", []))
    start = time.time()

    ckpt_path: Path | None = None
    pretraining: dict[str, Any] | None = record.get("pretraining")
    if resume_dir is not None:
        # Every file the resume needs is checked before any env worker starts.
        ckpt_path, ckpt_steps = latest_checkpoint(out)
        norm_ckpt = ckpt_path.with_name(f"{CKPT_PREFIX}_vecnormalize_{ckpt_steps}_steps.pkl")
        buffer = ckpt_path.with_name(f"{CKPT_PREFIX}_replay_buffer_{ckpt_steps}_steps.pkl")
        if config.normalize:
            _require(norm_ckpt, "the VecNormalize statistics of")
        if config.algo == "sac":
            _require(buffer, "the replay buffer of")
        _close_interrupted_segment(segments, ckpt_path, ckpt_steps)

    venv = _vec_env(config, config.n_envs, config.vec_env)
    # A --modes run draws its curve from its own episodes (ModeCurve): no eval env.
    eval_env = None if config.modes else _vec_env(config, 1, "dummy")
    if ckpt_path is not None:
        if config.normalize:
            venv = VecNormalize.load(str(norm_ckpt), venv)
            venv.training = True
    elif config.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=config.hparams["gamma"])
    if config.normalize and eval_env is not None:
        # Evaluation sees observations normalised by the training statistics (synced by
        # EvalCallback) and the env's raw rewards.
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    venv.seed(config.seed)
    if eval_env is not None:
        eval_env.seed(config.seed + 1)

    if ckpt_path is not None:
        model = algo_cls[config.algo].load(str(ckpt_path), env=venv, device="cpu")
        if config.algo == "sac":
            model.load_replay_buffer(str(buffer))
        # Fresh seeds for the continued episodes, so they do not replay the first ones.
        venv.seed(config.seed + model.num_timesteps)
        model.set_random_seed(config.seed + model.num_timesteps)
    else:
        model = algo_cls[config.algo](
            "MlpPolicy",
            venv,
            seed=config.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=str(out / "tb"),
            policy_kwargs={"net_arch": list(config.net_arch)},
            **config.hparams,
        )
        if config.pretrain_episodes:
            pretraining = _pretrain(model, config, venv, out)
    if config.bc_weight:
        _anchor(model, config, out)
    segment: dict[str, Any] = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "started_unix": round(start, 1),
        "from_timesteps": int(model.num_timesteps),
        "resumed_from": str(ckpt_path) if ckpt_path is not None else None,
        **provenance(),
    }
    run_record = {
        "format_version": FORMAT_VERSION,
        "config": asdict(config),
        "command": config.command(),
        "segments": segments + [segment],
        "versions": versions(),
        "pretraining": pretraining,
    }
    write_json_atomic(out / RUN_FILE, run_record)

    per_env = max(config.n_envs, 1)
    callbacks = [
        CheckpointCallback(
            save_freq=max(config.checkpoint_freq // per_env, 1),
            save_path=str(out / "checkpoints"),
            name_prefix=CKPT_PREFIX,
            save_replay_buffer=config.algo == "sac",
            save_vecnormalize=config.normalize,
        ),
    ]
    if config.critic_warmup_steps:
        callbacks.append(
            CriticWarmup.make(actor_parameters(model, config.algo), config.critic_warmup_steps)
        )
    if config.modes:
        callbacks.append(ModeCurve.make(config, out, max(config.eval_freq // per_env, 1)))
    else:
        callbacks.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=config.eval_episodes,
                eval_freq=max(config.eval_freq // per_env, 1),
                best_model_save_path=str(out / "best"),
                log_path=str(out / "eval"),
                deterministic=True,
                verbose=0,
            )
        )
    if config.wall_limit_s:
        callbacks.append(WallLimit.make(config.wall_limit_s, start))
    if config.progress_bar:
        callbacks.append(TqdmProgress.make(config.timesteps, int(model.num_timesteps)))
    remaining = max(config.timesteps - int(model.num_timesteps), 0)
    model.learn(
        total_timesteps=remaining,
        callback=CallbackList(callbacks),
        tb_log_name=config.algo,
        reset_num_timesteps=False,
    )
    train_wall = time.time() - start

    model.save(str(out / MODEL_FILE))
    norm_meta: dict[str, Any] | None = None
    if config.normalize:
        norm_meta = _save_obs_stats(venv, out / NORM_FILE)
    venv.close()
    if eval_env is not None:
        eval_env.close()

    operator: Any = TrainedOperator.from_files(out, model, norm_meta)
    limits_record = None if config.human else limits_meta(config)
    body_record = body_meta(config) if config.human else None
    if limits_record is not None:
        operator = limited(operator, limits_record)
    if body_record is not None:
        operator = embodied(operator, body_record)
    evaluation = evaluate(operator, config)
    segment.update(to_timesteps=int(model.num_timesteps), wall_time_s=round(train_wall, 1))
    if int(model.num_timesteps) < config.timesteps:
        segment["stopped_by_wall_limit_s"] = config.wall_limit_s
    all_segments = segments + [segment]
    meta = {
        **run_record,
        "algo": config.algo,
        "assistance": config.assistance,
        "seed": config.seed,
        "timesteps": int(model.num_timesteps),
        "env_id": pvf_gym.ENV_ID,
        "files": {"model": MODEL_FILE, "vecnormalize": NORM_FILE if config.normalize else None},
        "normalize": norm_meta,
        "observation_shape": list(model.observation_space.shape),
        "action_shape": list(model.action_space.shape),
        "segments": all_segments,
        "train_wall_time_s": round(sum(s.get("wall_time_s", 0.0) for s in all_segments), 1),
        "final_eval_wall_time_s": round(time.time() - start - train_wall, 1),
        "evaluation": evaluation,
        "limits": limits_record,
        "body": body_record,
        "scenes": body_record["env_ids"] if body_record else [pvf_gym.ENV_ID],
        "pretraining": pretraining,
        "modes": list(config.modes),
        "learning_curve": read_curve(out),
        "argv": sys.argv,
    }
    write_json_atomic(out / META_FILE, meta)
    write_json_atomic(out / RUN_FILE, {**run_record, "segments": all_segments})
    return out


PRETRAIN_DATA = "pretrain_data.npz"
"""The labelled imitation data of a ``--bc-weight`` run (raw observations, labels)."""


class SceneCycle(gym.Env[Any, Any]):
    """The scenes of a ``human`` run as one env for imitation: episode ``seed`` is on scene
    ``seed % n`` (``index`` says which), so the teacher's episodes cover every scene."""

    def __init__(self, envs: list[gym.Env[Any, Any]]) -> None:
        self.envs = envs
        self.index = 0
        self.observation_space = envs[0].observation_space
        self.action_space = envs[0].action_space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the scene of ``seed`` (the next one in turn without a seed)."""
        self.index = (self.index + 1) % len(self.envs) if seed is None else seed % len(self.envs)
        return self.envs[self.index].reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step the current scene."""
        return self.envs[self.index].step(action)

    def close(self) -> None:
        """Close every scene's env."""
        for env in self.envs:
            env.close()


def _body_teacher(config: TrainConfig) -> tuple[SceneCycle, Any]:
    """The scenes of a ``human`` run and the label of the route teacher in its body.

    Each scene's teacher plans its routes from the scene's geometry
    (:meth:`agents.route.RouteTeacher.from_env`) and sees the world as the body does, one
    reaction delay late; its label is the planned point it would command
    (:meth:`~agents.route.RouteTeacher.plan_command`).
    """
    envs = [make_body_env(config, env_id) for env_id in config.env_ids]
    delay = body_params(**config.person).delay
    teachers = [RouteTeacher.from_env(env, delay_s=delay) for env in envs]
    cycle = SceneCycle(envs)

    def label(obs: Any) -> Any:
        return teachers[cycle.index].plan_command(obs, config.reach)

    return cycle, label


def _pretrain(model: Any, config: TrainConfig, venv: Any, out: Path) -> dict[str, Any]:
    """Imitate the route teacher (:mod:`agents.pretrain`) before the RL algorithm starts.

    The fitted observation statistics become the ``VecNormalize`` statistics, so the
    policy sees the observations it was fitted on; SAC's replay buffer starts with the
    teacher-driven transitions (raw observations and rewards, as SB3 stores them). With
    ``bc_weight`` the labelled data is kept in ``out/pretrain_data.npz`` for the
    imitation term, so a resumed run keeps it too.
    """
    env: Any
    if config.human:
        env, label = _body_teacher(config)
    else:
        limits = config.limits()
        assert limits is not None
        env = make_env(config.assistance, config.env_kwargs, config.max_episode_steps,
                       config.modes, limits, config.mode_weights)  # fmt: skip
        teacher = RouteTeacher.from_env(env, delay_s=limits.delay_s,
                                        force_limit=limits.force_limit_n)  # fmt: skip

        def label(obs: Any) -> Any:
            return teacher(obs, {})

    driven, data, mean, var, record = pretrain(
        model, config.algo, env, label, config.pretrain_config(), config.seed + 7_000_000,
        normalize_obs=config.normalize,
    )  # fmt: skip
    env.close()
    if config.bc_weight:
        with atomic_write(out / PRETRAIN_DATA, "wb") as fh:
            np.savez(fh, obs=data.obs, labels=data.labels)
    if config.normalize:
        venv.obs_rms.mean, venv.obs_rms.var = mean.copy(), var.copy()
        venv.obs_rms.count = float(len(driven.obs))
    if config.algo == "sac":
        n = venv.num_envs
        for i in range(0, len(driven.obs) - n + 1, n):
            sl = slice(i, i + n)
            model.replay_buffer.add(
                driven.obs[sl], driven.next_obs[sl], driven.actions[sl], driven.rewards[sl],
                driven.dones[sl], [{} for _ in range(n)],
            )  # fmt: skip
        record["replay_buffer_prefill"] = int(model.replay_buffer.size() * n)
    return record


def _anchor(model: Any, config: TrainConfig, out: Path) -> None:
    """Wrap the actor's optimizer in an :class:`~agents.pretrain.AnchoredOptimizer`."""
    path = out / PRETRAIN_DATA
    _require(path, "the imitation data (--bc-weight) of")
    with np.load(path) as data:
        obs, labels = data["obs"], data["labels"]
    venv = model.get_vec_normalize_env()

    def seen(raw: Any) -> Any:
        return raw if venv is None else venv.normalize_obs(raw)

    holder = model.actor if config.algo == "sac" else model.policy
    holder.optimizer = AnchoredOptimizer(
        holder.optimizer, model, config.algo, obs, labels, config.bc_weight, seen,
        seed=config.seed + int(model.num_timesteps),
    )  # fmt: skip


class CriticWarmup:
    """Freeze the actor for the first ``steps`` timesteps, so the critic learns the
    pretrained policy's values before its gradients steer that policy."""

    @staticmethod
    def make(params: list[Any], steps: int) -> Any:
        """The callback; checks the timestep count before every gradient phase."""
        from stable_baselines3.common.callbacks import BaseCallback

        class _Warmup(BaseCallback):
            def _set(self) -> None:
                trainable = self.num_timesteps > steps
                for p in params:
                    p.requires_grad_(trainable)

            def _on_training_start(self) -> None:
                self._set()

            def _on_rollout_end(self) -> None:
                self._set()

            def _on_step(self) -> bool:
                return True

        return _Warmup()


def _require(path: Path, what: str) -> None:
    """Resuming needs ``path``; name it when a checkpoint is incomplete."""
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: {what} the checkpoint to resume from")


def _close_interrupted_segment(
    segments: list[dict[str, Any]], ckpt_path: Path, ckpt_steps: int
) -> None:
    """Give an interrupted segment its wall time up to the checkpoint the run resumes from.

    A killed run never wrote its wall time; the checkpoint's modification time tells how
    long it trained for the steps that are kept (the work after it is lost and redone).
    """
    if segments and "wall_time_s" not in segments[-1]:
        last = segments[-1]
        started = float(last.get("started_unix", ckpt_path.stat().st_mtime))
        last.update(
            interrupted=True,
            to_timesteps=ckpt_steps,
            wall_time_s=round(max(ckpt_path.stat().st_mtime - started, 0.0), 1),
        )


def _save_obs_stats(venv: Any, path: Path) -> dict[str, Any]:
    """Freeze VecNormalize's observation statistics into ``path`` (npz, written atomically)."""
    rms = venv.obs_rms
    with atomic_write(path, "wb") as fh:
        np.savez(fh, mean=rms.mean, var=rms.var, count=np.array(rms.count))
    return {"clip_obs": float(venv.clip_obs), "epsilon": float(venv.epsilon), "norm_obs": True}



__all__ = [
    "ALGOS",
    "CKPT_PREFIX",
    "CURVE_FILE",
    "DEFAULT_HPARAMS",
    "DEFAULT_NET",
    "EVAL_SEED_BASE",
    "RUN_FILE",
    "CriticWarmup",
    "ModeCurve",
    "TrainConfig",
    "curve_point",
    "evaluate",
    "limits_meta",
    "make_env",
    "pin_threads",
    "resume",
    "summarize",
    "train",
    "versions",
]
