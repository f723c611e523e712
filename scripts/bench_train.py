"""PPO training speed on ``pvf_gym/Cupboard-v0`` beside Gymnasium's ``Pusher-v5``, one run.

    .venv/bin/python scripts/bench_train.py [--timesteps 8192] [--n-envs 2] [--vec-env dummy]
    .venv/bin/python scripts/bench_train.py --vec-env native   # Cupboard native, Pusher subproc

Both envs are trained by the same PPO (same hyperparameters and network as ``pvf train
--algo ppo``'s defaults, VecNormalize, the same number and kind of vectorised envs, one
torch and one BLAS thread), for the same number of timesteps, interleaved in rounds so
both see the same machine load. It prints the training fps of each (timesteps over the
wall time of ``model.learn``, rollouts plus updates) and Cupboard/Pusher (target >= 1.0).
Pusher-v5 is a 7-DoF MuJoCo arm too, with plain position actuators and no controller;
Cupboard-v0 runs the paper's controller at each of its 10 physics steps per env step.
Gymnasium's MuJoCo envs import ``imageio`` (the ``gymnasium[mujoco]`` extra), which the
``rl`` extra does not pull in: ``pip install imageio`` first. With ``--vec-env native``
Cupboard-v0 runs on the batched vector env (``agents.vector``, its copies on numba's
threads, so numba's thread count is not pinned here) and Pusher-v5 on SB3's
``SubprocVecEnv``, its fastest choice.
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import gymnasium as gym  # noqa: E402

import pvf_gym  # noqa: E402
from agents.training import DEFAULT_HPARAMS, DEFAULT_NET, pin_threads  # noqa: E402


def _make(env_id: str) -> gym.Env:
    import pvf_gym  # noqa: F401  (registers Cupboard-v0 in a fresh worker)

    return gym.make(env_id)


def train_fps(env_id: str, timesteps: int, n_envs: int, vec_env: str, seed: int) -> float:
    """Timesteps per second of one PPO ``learn`` call on ``env_id`` (setup excluded)."""
    import functools

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import (
        DummyVecEnv,
        SubprocVecEnv,
        VecMonitor,
        VecNormalize,
    )

    fns = [functools.partial(_make, env_id)] * n_envs
    if vec_env == "native" and env_id == pvf_gym.ENV_ID:
        from agents.vector import NativeVecEnv

        venv = NativeVecEnv(n_envs, {}, pvf_gym.MAX_EPISODE_STEPS)
    elif vec_env in ("subproc", "native"):
        venv = SubprocVecEnv(fns)
    else:
        venv = DummyVecEnv(fns)
    venv = VecNormalize(VecMonitor(venv), gamma=DEFAULT_HPARAMS["ppo"]["gamma"])
    model = PPO(
        "MlpPolicy",
        venv,
        seed=seed,
        device="cpu",
        policy_kwargs={"net_arch": DEFAULT_NET["ppo"]},
        **DEFAULT_HPARAMS["ppo"],
    )
    venv.reset()
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    elapsed = time.perf_counter() - start
    venv.close()
    return model.num_timesteps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=8192, help="per env id and round")
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--vec-env", choices=("subproc", "dummy", "native"), default="subproc")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    try:
        import imageio  # noqa: F401
    except ImportError:
        raise SystemExit(
            "Pusher-v5 needs imageio (gymnasium[mujoco]): pip install imageio"
        ) from None
    pin_threads()
    rates: dict[str, list[float]] = {pvf_gym.ENV_ID: [], "Pusher-v5": []}
    for r in range(args.rounds):
        for env_id in rates:
            rates[env_id].append(
                train_fps(env_id, args.timesteps, args.n_envs, args.vec_env, args.seed + r)
            )
    cup, push = (max(v) for v in rates.values())
    print(
        f"PPO, {args.n_envs} {args.vec_env} envs, {args.timesteps} timesteps, n_steps "
        f"{DEFAULT_HPARAMS['ppo']['n_steps']}/env, net {DEFAULT_NET['ppo']}, best of "
        f"{args.rounds} rounds"
    )
    for env_id, values in rates.items():
        print(f"  {env_id:<22} {max(values):8.0f} fps   (rounds: {[round(v) for v in values]})")
    print(f"  ratio Cupboard/Pusher  {cup / push:8.2f}   (target >= 1.0)")


if __name__ == "__main__":
    main()
