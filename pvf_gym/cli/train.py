"""``pvf train``: train an operator with stable-baselines3 (PPO or SAC).

    pvf train --algo ppo --assistance multi --timesteps 600000 --seed 0 --out runs/ppo_multi
    pvf train --resume runs/ppo_multi            # continue from the latest checkpoint
    pvf train --algo ppo --modes none,single,multi --out runs/ppo   # a practised user
    pvf train --algo ppo --modes none --out runs/ppo_naive          # a naive user
    pvf train --algo ppo --modes none,single,multi --body limits --pretrain-episodes 60 \
        --critic-warmup-steps 20000 --out runs/ppo_limits  # the older force command

A ``--modes`` run trains a policy in a person's body (``agents.body``) on every registered
scene, with the human cost (``agents.human_cost``) as its reward, never shown the guides;
``--body limits`` trains a force command under a person's limits on the env's reward.

The options beyond --algo, --assistance, --timesteps, --seed and --out (envs, normalisation,
episode length, network, hyperparameters, env reward kwargs) have defaults, shown by
``pvf train --help``; every value used, defaulted or not,
is written into ``model.json`` as one explicit command line.
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path
from typing import Any, NoReturn

from agents.body import REACH
from agents.limits import (
    DEFAULT_ARM_DAMPING_NS_PER_M,
    DEFAULT_DELAY_S,
    DEFAULT_FORCE_LIMIT_N,
    DEFAULT_FORCE_RATE_N_PER_S,
)
from agents.training_config import BODIES
from pvf_gym.cli.errors import usage_error
from pvf_gym.control import ASSISTANCE_MODES


def _key_value(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE a Python literal (``3e-4``, ``'x'``, ``[64, 64]``) or a word."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return key, value


def _int_list(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated ints, got {text!r}") from exc


def _mode_list(text: str) -> list[str]:
    modes = [v for v in text.split(",") if v]
    bad = [m for m in modes if m not in ASSISTANCE_MODES]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown modes {bad}; valid: {ASSISTANCE_MODES}")
    return modes


def add_parser(sub: Any) -> None:
    """Register the ``train`` subcommand."""
    p = sub.add_parser(
        "train",
        help="train an operator (PPO/SAC) with checkpoints, evaluation and TensorBoard logs",
        description="Train an operator on pvf_gym/Cupboard-v0 with stable-baselines3.",
    )
    p.add_argument("--algo", choices=("ppo", "sac"), help="required unless --resume")
    p.add_argument("--assistance", choices=ASSISTANCE_MODES, default="multi")
    p.add_argument("--timesteps", type=int, default=None, help="total env steps (default 500000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="run folder (default runs/<algo>_<mode>)")
    p.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="DIR",
        help="continue the run in DIR from its latest checkpoint (its recorded settings; "
        "--timesteps may raise the total)",
    )
    p.add_argument("--n-envs", type=int, default=None,
                   help="env copies (default 2; with --body human the number of --env-ids)")  # fmt: skip
    p.add_argument(
        "--vec-env", choices=("subproc", "dummy", "native"), default="subproc",
        help="subproc (default), dummy, or native: the batched compiled vector env "
        "(pvf_gym.envs.vector; with --modes each copy draws its mode and acts under the limits)",
    )  # fmt: skip
    p.add_argument(
        "--normalize",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="VecNormalize observations and rewards (default: on for PPO, off for SAC)",
    )
    p.add_argument("--max-episode-steps", type=int, default=None, help="training episode cap")
    p.add_argument("--net-arch", type=_int_list, default=None, help="hidden sizes, e.g. 64,64")
    p.add_argument(
        "--hparam", type=_key_value, action="append", default=[], metavar="KEY=VALUE",
        help="algorithm hyperparameter, e.g. learning_rate=3e-4 (repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--env-kwarg", type=_key_value, action="append", default=[], metavar="KEY=VALUE",
        help="env kwarg, e.g. success_bonus=20.0 (repeatable)",
    )  # fmt: skip
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="timesteps")
    p.add_argument("--eval-freq", type=int, default=25_000, help="timesteps")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--final-eval-episodes", type=int, default=20, help="per task and mode")
    p.add_argument("--final-eval-modes", type=_mode_list, default=list(ASSISTANCE_MODES))
    p.add_argument(
        "--modes", type=_mode_list, default=[],
        help="train one operator across these modes (drawn per episode, with the task) "
        "under a person's limits, e.g. none,single,multi; replaces --assistance",
    )  # fmt: skip
    p.add_argument(
        "--body", choices=BODIES, default="human",
        help="with --modes: 'human' (default): the policy commands a planned hand point and "
        "the arm of agents.person pushes (agents.body.HumanBody), trained on the human cost "
        "on every --env-ids scene; 'limits': a force command under a person's limits "
        "(--force-limit, --delay, --force-rate, --arm-damping) on the env's reward",
    )  # fmt: skip
    p.add_argument(
        "--env-ids", type=_env_list, default=[], metavar="ID[,ID...]",
        help="with --body human: the scenes trained on, one env copy each in turn (default: "
        "every registered scene); --n-envs defaults to their number",
    )  # fmt: skip
    p.add_argument(
        "--person", type=_key_value, action="append", default=[], metavar="KEY=VALUE",
        help="with --body human: a parameter of the body's person (agents.person.PersonParams, "
        "e.g. arm_stiffness=600; repeatable; the rest default)",
    )  # fmt: skip
    p.add_argument(
        "--reach", type=float, default=REACH, metavar="M",
        help=f"with --body human: metres of the planned point's offset per unit command "
        f"(default {REACH:g})",
    )  # fmt: skip
    for name, what in COST_OPTIONS.items():
        p.add_argument(
            f"--{name.replace('_', '-')}", type=float, default=None, metavar="W",
            help=f"with --body human: {what} (default: agents.human_cost.HumanCost.defaults)",
        )
    p.add_argument(
        "--force-limit", type=float, default=DEFAULT_FORCE_LIMIT_N, metavar="N",
        help=f"with --modes: largest force norm, N (default {DEFAULT_FORCE_LIMIT_N:g})",
    )  # fmt: skip
    p.add_argument(
        "--delay", type=float, default=DEFAULT_DELAY_S, metavar="S",
        help=f"with --modes: observation delay, s (default {DEFAULT_DELAY_S:g})",
    )  # fmt: skip
    p.add_argument(
        "--force-rate", type=float, default=DEFAULT_FORCE_RATE_N_PER_S, metavar="N_PER_S",
        help=f"with --modes: largest force change, N/s (default {DEFAULT_FORCE_RATE_N_PER_S:g})",
    )  # fmt: skip
    p.add_argument(
        "--mode-weights", type=lambda t: [float(v) for v in t.split(",") if v], default=[],
        help="with --modes: relative frequency of each mode, e.g. 2,1,1 (default uniform)",
    )  # fmt: skip
    p.add_argument(
        "--arm-damping", type=float, default=DEFAULT_ARM_DAMPING_NS_PER_M, metavar="NS_PER_M",
        help="with --modes: the arm's intrinsic damping on the current wrist velocity, N·s/m "
        f"(default {DEFAULT_ARM_DAMPING_NS_PER_M:g})",
    )  # fmt: skip
    p.add_argument(
        "--pretrain-episodes", type=int, default=0, metavar="N",
        help="with --modes: first imitate the route teacher (agents.route) on N teacher-driven "
        "episodes and N per DAgger round (default 0: no imitation)",
    )  # fmt: skip
    p.add_argument("--dagger-rounds", type=int, default=2, help="with --pretrain-episodes")
    p.add_argument(
        "--pretrain-noise", type=float, default=0.1,
        help="with --pretrain-episodes: s.d. of the noise on the teacher's commands",
    )  # fmt: skip
    p.add_argument(
        "--explore-std", type=float, default=0.1,
        help="with --pretrain-episodes: the policy's exploration s.d. when RL starts",
    )  # fmt: skip
    p.add_argument(
        "--critic-warmup-steps", type=int, default=0, metavar="N",
        help="freeze the actor for the first N timesteps so the critic learns first",
    )  # fmt: skip
    p.add_argument(
        "--bc-weight", type=float, default=0.0, metavar="LAMBDA",
        help="with --pretrain-episodes: keep λ·MSE(policy, teacher) on the imitation data in "
        "the actor's loss while the RL algorithm fine-tunes (default 0: none)",
    )  # fmt: skip
    p.add_argument(
        "--curve-episodes", type=int, default=4,
        help="with --modes: episodes per task and mode at each learning-curve point",
    )  # fmt: skip
    p.add_argument(
        "--wall-limit", type=float, default=0.0, metavar="S",
        help="stop learning after S seconds of wall time, whatever --timesteps says (the "
        "timesteps reached are recorded; default 0: no limit)",
    )  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--backend", choices=("local", "ray"), default="local",
        help="ray: every --algos x --seeds run as a Ray task, each in OUT/<algo>_seed<seed> "
        "(agents.distributed); local (default): one run, or that grid one after another",
    )  # fmt: skip
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="with --backend ray: the cluster to join (default: a local Ray instance)")  # fmt: skip
    p.add_argument("--seeds", type=_int_list, default=[], help="a grid of runs: e.g. 0,1,2")
    p.add_argument("--algos", type=_algo_list, default=[], help="a grid of runs: e.g. ppo,sac")
    p.set_defaults(func=run)


COST_OPTIONS = {
    "progress_weight": "human cost per metre of geodesic progress to the goal",
    "time_weight": "human cost per second",
    "effort_weight": "human cost per N^2 s of the arm's force",
    "jerk_weight": "human cost per m^2/s^5 s of the wrist's jerk",
    "collision_penalty": "human cost per collision event",
    "success_bonus": "human reward for placing the object",
}
"""The human cost's weights as ``pvf train`` options (:class:`agents.human_cost.HumanCost`)."""


def _env_list(text: str) -> list[str]:
    import pvf_gym

    known = [pvf_gym.ENV_ID, *pvf_gym.SCENE_ENVS]
    ids = [v for v in text.split(",") if v]
    bad = [e for e in ids if e not in known]
    if bad or not ids:
        raise argparse.ArgumentTypeError(f"unknown env ids {bad or text!r}; valid: {', '.join(known)}")
    return ids


def _algo_list(text: str) -> list[str]:
    algos = [v for v in text.split(",") if v]
    bad = [a for a in algos if a not in ("ppo", "sac")]
    if bad or not algos:
        raise argparse.ArgumentTypeError(f"unknown algos {bad or text!r}; valid: ppo, sac")
    return algos


def run(args: argparse.Namespace) -> int:
    """Build the configuration, train, print where the model and its record are."""
    import json

    from agents.distributed import grid_requested, train_grid
    from agents.training import resume, train

    if grid_requested(args):
        try:
            return train_grid(args, run)
        except ValueError as exc:
            _usage_error(str(exc))

    if args.resume is None and args.algo is None:
        _usage_error("--algo is required (or --resume DIR)")
    if args.resume is not None:
        out = resume(args.resume, args.timesteps)
    else:
        try:
            config = _config(args)
        except ValueError as exc:
            _usage_error(str(exc))
        out = train(config)
    meta = json.loads((out / "model.json").read_text())
    print(f"model: {out / 'model.zip'}  record: {out / 'model.json'}")
    print(f"timesteps {meta['timesteps']}, train wall time {meta['train_wall_time_s']:.0f} s")
    evaluation = meta["evaluation"]
    scenes = evaluation.get("scenes", {meta["env_id"]: evaluation})
    for env_id, scene in scenes.items():
        if len(scenes) > 1:
            print(f"  {env_id}")
        for mode in meta["config"]["final_eval_modes"]:
            for task, r in scene[mode].items():
                print(
                    f"  {mode:<6} {task:<6} success {100 * r['success_rate']:5.1f}%  "
                    f"time {r['mean_time_s']:5.2f} s  collisions {r['mean_collisions']:.2f} / trial"
                )
    return 0


def _config(args: argparse.Namespace) -> Any:
    """The :class:`~agents.training.TrainConfig` of the parsed flags (ValueError if invalid)."""
    import pvf_gym
    from agents.training import TrainConfig

    normalize = args.algo == "ppo" if args.normalize is None else args.normalize
    name = "modes" if args.modes else args.assistance
    human = bool(args.modes) and args.body == "human"
    scenes = args.env_ids or [pvf_gym.ENV_ID, *pvf_gym.SCENE_ENVS]
    n_envs = args.n_envs if args.n_envs is not None else (len(scenes) if human else 2)
    cost = {k: getattr(args, k) for k in COST_OPTIONS if getattr(args, k) is not None}
    return TrainConfig(
        algo=args.algo,
        assistance=args.assistance,
        timesteps=args.timesteps or 500_000,
        seed=args.seed,
        out=str(args.out or Path("runs") / f"{args.algo}_{name}"),
        n_envs=n_envs,
        vec_env=args.vec_env,
        normalize=normalize,
        env_kwargs=dict(args.env_kwarg),
        max_episode_steps=args.max_episode_steps or pvf_gym.MAX_EPISODE_STEPS,
        net_arch=args.net_arch or [],
        hparams=dict(args.hparam),
        checkpoint_freq=args.checkpoint_freq,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        final_eval_episodes=args.final_eval_episodes,
        final_eval_modes=args.final_eval_modes,
        progress_bar=not args.no_progress,
        modes=args.modes,
        force_limit_n=args.force_limit,
        delay_s=args.delay,
        force_rate_n_per_s=args.force_rate,
        curve_episodes=args.curve_episodes,
        mode_weights=args.mode_weights,
        arm_damping_ns_per_m=args.arm_damping,
        pretrain_episodes=args.pretrain_episodes,
        dagger_rounds=args.dagger_rounds,
        pretrain_noise=args.pretrain_noise,
        explore_std=args.explore_std,
        critic_warmup_steps=args.critic_warmup_steps,
        bc_weight=args.bc_weight,
        body=args.body,
        env_ids=list(args.env_ids) if human else [],
        person=dict(args.person),
        cost=cost,
        reach=args.reach,
        wall_limit_s=args.wall_limit,
    )


def _usage_error(message: str) -> NoReturn:
    """A user error of this command (see :func:`pvf_gym.cli.errors.usage_error`)."""
    usage_error("pvf train", message)
