"""``pvf benchmark``: the paper's pilot study (Fig. 4) with synthetic operators."""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from pvf_gym import assist
from pvf_gym.benchmark.backends import BackendError, import_ray
from pvf_gym.benchmark.design import (
    DEFAULT_METHOD,
    POPULATION_FACTORY,
    SCRIPTED_FACTORY,
    EpisodeSpec,
    OperatorSpec,
    check_choices,
    check_env_id,
    check_env_kwargs,
    check_methods,
    check_same_env_kwargs,
    check_same_scene,
    make_design,
    nest_dotted,
    population_specs,
    resolve_factory,
    scene_folders,
)
from pvf_gym.benchmark.runner import DEFAULT_BATCH
from pvf_gym.benchmark.values import EnvKwargError, parse_query, parse_value
from pvf_gym.benchmark.worker import EpisodeError
from pvf_gym.cli.errors import usage_error
from pvf_gym.control import ASSISTANCE_MODES

DEFAULT_OPERATORS = "population,ppo,sac"
METHODS_OPERATORS = "population"
"""The operators of a comparison of methods (``--methods`` beyond the default): the people."""


def resolve_operators(operators: str | None, methods: Sequence[str]) -> str:
    """``--operators`` as given, else ``METHODS_OPERATORS`` (the people) when ``methods``
    are more than the default one, else ``DEFAULT_OPERATORS``."""
    if operators is not None:
        return operators
    return DEFAULT_OPERATORS if tuple(methods) == (DEFAULT_METHOD,) else METHODS_OPERATORS
"""The calibrated scripted population and the two operators trained across modes."""


def _count(n: int, noun: str) -> str:
    """``1 operator``, ``2 operators``: a count with its noun in the right number."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def add_parser(sub: Any) -> None:
    """Register the ``benchmark`` subcommand."""
    p = sub.add_parser("benchmark", help="three-mode comparison: table, figure, statistics")
    add_design_arguments(p, DEFAULT_OPERATORS, METHODS_OPERATORS)
    p.add_argument(
        "--scene-seeds",
        default=None,
        metavar="SEEDS",
        help="with a family --env-id (pvf_gym/Shelves-v0): the scenes to run, N, A-B or "
        "A,B,C (e.g. 0-19); one run per scene in OUT/scene_seed-<k>/ (scene_seed=k in its "
        "design.json), joined in OUT/episodes.csv with a scene_seed column and in "
        "family.md, whose mixed models take the scene as a random factor; --operators "
        f"defaults to {METHODS_OPERATORS!r} (no trained operator knows a generated scene)",
    )
    p.add_argument("--verbose", action="store_true",
                   help="print all of table.md (paired comparisons, mixed models, verdicts); "
                   "by default only the main table and where the files are")  # fmt: skip
    p.set_defaults(func=run)


def add_design_arguments(
    p: argparse.ArgumentParser, default_operators: str, methods_operators: str | None = None
) -> None:
    """The flags that make a design and run it, shared by ``pvf benchmark`` and ``pvf sweep``.

    ``methods_operators``: the operators when ``--methods`` names methods other than the
    default and ``--operators`` is not given (:func:`resolve_operators`).
    """
    also = (f"; with --methods other than {DEFAULT_METHOD!r}: {methods_operators!r}, so a "
            "comparison of methods ranks them for people") if methods_operators else ""  # fmt: skip
    p.add_argument(
        "--operators",
        default=None if methods_operators else default_operators,
        help=f"(default {default_operators!r}{also}) "
        "comma-separated: 'population' (people with their own route, arm and reliance: "
        "agents.person), 'scripted' (the older scripted styles, agents.human), shipped "
        "trained operators by "
        "name, or [NAME=]MODULE:FACTORY[?KEY=VALUE&KEY=VALUE...]: a factory imported with the "
        "current folder on sys.path (like python -m), called with the KEY=VALUE kwargs (parsed "
        "as in --env-kwarg), shown as NAME (default: FACTORY); e.g. "
        "'population,fast=my_ops:make?gain=2&noise=0.1'. It must return an object with "
        "reset(seed) and __call__(obs, info) -> action (pvf_gym.benchmark.Operator)",
    )
    p.add_argument(
        "--by",
        choices=("auto", "pooled", "operator", "reliance"),
        default="auto",
        help="'operator': table, figure facets and statistics per operator group (the "
        "population is one group, every other operator its own); 'reliance': per reliance "
        "tercile of the users that have one (see users.csv), other operators apart; 'pooled': one "
        "table over all operators; 'auto' (default): per operator group when the operators "
        "form more than one group, else pooled",
    )
    p.add_argument(
        "--users", type=int, default=4, help="population size (with --operators population)"
    )
    p.add_argument(
        "--change-of-mind",
        type=float,
        default=None,
        metavar="P",
        help="probability per episode that each person of 'population' first intends another "
        "task and switches on the way (default: the population's own, 0 as in the paper's "
        "protocol); a design factor, recorded in design.json with each person",
    )
    p.add_argument("--episodes", type=int, default=10, help="episodes per user, task and mode")
    p.add_argument(
        "--modes", default=",".join(ASSISTANCE_MODES), help="comma-separated assistance modes"
    )
    p.add_argument("--tasks", default=None,
                   help="comma-separated tasks (default: all of the env's, i.e. its guides' names)")  # fmt: skip
    p.add_argument(
        "--methods",
        default=DEFAULT_METHOD,
        help=f"(default {DEFAULT_METHOD!r}) comma-separated assistance methods compared in "
        "'multi' (the env's assistance_method): registered names (pvf_gym.assist.available(): "
        f"{','.join(assist.available())}) or MODULE:FACTORY, each with its own parameters "
        "as NAME?KEY=VALUE&KEY=VALUE ('paper,escape?escape_factor=50', its label in every "
        "report); 'none' and 'single' run once and are shared by every method; "
        "leaderboard.md ranks them per scene and operator group, with the price of unknown "
        "intent (multi / single), and pareto.png plots each scene's error against effort",
    )
    p.add_argument(
        "--env-id",
        action="append",
        default=None,
        metavar="ENV_ID",
        help="registered env to benchmark (default pvf_gym/Cupboard-v0; also "
        "pvf_gym/CupboardThree-v0, pvf_gym/CupboardArm6-v0, pvf_gym/Fork-v0); repeatable: "
        "one run per scene in OUT/<env id>/ and one leaderboard.md over them",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes (default: all cores; with --backend ray, every CPU of the cluster)",
    )
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="episodes each worker steps at once through the native vector env (default "
        f"{DEFAULT_BATCH}, where one worker's episode rate stops growing: "
        "scripts/bench_benchmark.py measures it); results are the same bytes for any N",
    )
    add_backend_arguments(p)
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: a new one under runs/); rerun to resume",
    )
    p.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="pass KEY=VALUE to every env (a CupboardEnv keyword; true/false, none, numbers "
        "are parsed, anything else or a quoted value is a string); repeatable",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true",
                   help="when an episode raises, print the traceback as well as the one line")  # fmt: skip


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    """``--backend local|ray`` and ``--ray-address``, shared with ``pvf sweep``."""
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="'local' (default): a process pool on this machine; 'ray': Ray actors on the "
        'cluster of --ray-address, or on a local Ray instance (pip install -e ".[ray]")',
    )
    p.add_argument(
        "--ray-address",
        default=None,
        metavar="auto|HOST:PORT",
        help="with --backend ray: the cluster to join ('auto': the one `ray start` runs "
        "here); default: start a local Ray instance",
    )


def check_backend(backend: str, ray_address: str | None) -> None:
    """Before any work: Ray importable for ``--backend ray``, an address only with it."""
    if ray_address and backend != "ray":
        raise BackendError(f"--ray-address {ray_address!r} needs --backend ray")
    if backend == "ray":
        import_ray(local=not ray_address)


def check_change_of_mind(value: float | None) -> float | None:
    """``--change-of-mind P``: None, or a probability in [0, 1] (else a ValueError)."""
    if value is not None and not 0.0 <= value <= 1.0:
        raise ValueError(f"--change-of-mind {value!r} must be a probability in [0, 1]")
    return value


def factory_spec(entry: str) -> OperatorSpec:
    """One ``[NAME=]MODULE:FACTORY[?KEY=VALUE&...]`` entry of ``--operators`` as a spec.

    The name is split off at the first ``=`` before the ``:``, the kwargs after the first
    ``?``; values are parsed like ``--env-kwarg`` values. The factory is imported here, so
    a typo fails before any file is written.
    """
    head, _, query = entry.partition("?")
    name, sep, factory = head.partition("=")
    if not sep or ":" in name:
        name, factory = "", head
    name, factory = name.strip(), factory.strip()
    kwargs = parse_query(query, f"--operators {entry!r}", "factory kwarg")
    resolve_factory(factory)
    if sep and not name:
        raise ValueError(f"--operators {entry!r}: empty NAME before '='")
    return OperatorSpec(name or factory.split(":", 1)[1], factory, kwargs)


def operator_specs(
    text: str, users: int, seed: int, change_of_mind: float | None = None
) -> list[OperatorSpec]:
    """Turn ``--operators`` into specs; errors name the bad entry and what is valid.

    ``change_of_mind`` applies to the people of ``population`` only.
    """
    entries = [e.strip() for e in text.split(",")]
    if not any(entries):
        raise ValueError(
            "--operators is empty; give 'population', NAME[,NAME...] or MODULE:FACTORY"
        )
    if not all(entries):
        k = entries.index("") + 1
        raise ValueError(f"--operators {text!r}: entry {k} is empty; separate the entries "
                         "by single commas, e.g. 'population,ppo'")  # fmt: skip
    specs: list[OperatorSpec] = []
    for entry in entries:
        if entry == "population":
            specs += population_specs(users, seed, change_of_mind=change_of_mind)
            continue
        if entry == "scripted":
            specs += population_specs(users, seed, SCRIPTED_FACTORY, "scripted")
            continue
        if ":" in entry:
            specs.append(factory_spec(entry))
            continue
        import agents

        shipped = agents.available()
        if entry not in shipped:
            raise ValueError(f"unknown operator {entry!r}; shipped trained operators: {shipped}, "
                             "or 'population', or [NAME=]MODULE:FACTORY")  # fmt: skip
        specs.append(OperatorSpec(entry, "agents:load", {"name": entry}))
    return specs


def operator_groups(specs: Sequence[OperatorSpec]) -> dict[str, str]:
    """Operator name → its group for ``--by operator``: "population" or its own name.

    The scripted population members differ only by their sampled parameters, a sample of
    one kind of person, so they are reported together, as the users of a study are; any
    other operator (a trained policy, your own factory) is a kind of its own.
    """
    kinds = {POPULATION_FACTORY: "population", SCRIPTED_FACTORY: "scripted"}
    return {s.name: kinds.get(s.factory, s.name) for s in specs}


def resolve_by(by: str, specs: Sequence[OperatorSpec]) -> str:
    """``--by auto``: per operator group when there is more than one group, else pooled."""
    if by != "auto":
        return by
    return "operator" if len(set(operator_groups(specs).values())) > 1 else "pooled"


def parse_env_kwargs(tokens: Sequence[str]) -> dict[str, Any]:
    """The ``--env-kwarg KEY=VALUE`` flags as a dict; errors name the token and what is valid.

    ``KWARG.KEY=VALUE`` sets one entry of a dict-valued kwarg, e.g.
    ``assistance_params.escape_factor=120`` (see :func:`~pvf_gym.benchmark.design.nest_dotted`).

    Keys are checked against the env's signature here, before any file is written, so a
    typo costs nothing; the values are checked by building one env (see ``run``).
    """
    kwargs: dict[str, Any] = {}
    for token in tokens:
        key, sep, raw = token.partition("=")
        key = key.strip()
        if not sep:
            raise EnvKwargError(f"--env-kwarg {token!r} has no '='; write KEY=VALUE")
        if not key:
            raise EnvKwargError(f"--env-kwarg {token!r} has an empty key; write KEY=VALUE")
        if not raw:
            raise EnvKwargError(
                f"--env-kwarg {token!r} has no value; write KEY=VALUE "
                "(KEY=none for None, KEY='' for an empty string)"
            )
        if key in kwargs:
            raise EnvKwargError(
                f"--env-kwarg {key!r} given twice ({key}={kwargs[key]!r} and {token!r}); "
                "give each key once"
            )
        value = parse_value(raw)
        try:
            check_env_kwargs({key: value})
        except ValueError as exc:
            raise EnvKwargError(f"--env-kwarg {token!r}: {exc}") from exc
        kwargs[key] = value
    return nest_dotted(kwargs)


def previous_design(path: Path) -> dict[str, Any] | None:
    """The ``design.json`` an earlier run left in the output folder, or None if there is none."""
    if not path.exists():
        return None
    try:
        design = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(
            f"{path} is not a readable design.json ({exc}); use another --out folder"
        ) from exc
    if not isinstance(design, dict):
        raise ValueError(f"{path} is not a design.json of pvf benchmark; use another --out folder")
    return design


def command_line() -> str | None:
    """The ``pvf ...`` command this process runs, or None when it is not the ``pvf`` script."""
    return " ".join(["pvf", *sys.argv[1:]]) if sys.argv[0].endswith("pvf") else None


def design_record(
    args: argparse.Namespace,
    specs: Sequence[OperatorSpec],
    tasks: Sequence[str],
    modes: Sequence[str],
    env_kwargs: dict[str, Any],
    design: Sequence[EpisodeSpec],
    env_id: str | None = None,
    methods: Sequence[str] = (DEFAULT_METHOD,),
) -> dict[str, Any]:
    """The ``design.json`` of a run (``pvf sweep`` writes one per grid point too)."""
    from pvf_gym import ENV_ID

    return {
        "env_id": env_id or ENV_ID, "methods": list(methods), "command": command_line(),
        "operators": [{"name": s.name, "factory": s.factory, "kwargs": s.kwargs} for s in specs],
        **({"by": args.by, "operator_groups": operator_groups(specs)} if args.by != "pooled" else {}),
        "tasks": list(tasks), "modes": list(modes), "episodes": args.episodes, "seed": args.seed,
        "env_kwargs": env_kwargs,
        "episodes_planned": [{"user": s.user, "task": s.task, "mode": s.mode, "episode": s.episode,
                              "seed": s.seed, "order": s.order, "method": s.method} for s in design],
    }  # fmt: skip


def batch_of(args: argparse.Namespace) -> int:
    """``--batch``, or the measured default."""
    return DEFAULT_BATCH if args.batch is None else int(args.batch)


def describe_batch(args: argparse.Namespace) -> str:
    """``batch 16 (default)`` or ``batch 4``: what the run stepped at once, for the summary line."""
    return f"batch {batch_of(args)}" + (" (default)" if args.batch is None else "")


def check_counts_and_modes(args: argparse.Namespace) -> tuple[str, ...]:
    """``--episodes`` and ``--workers`` at least 1, and the ``--modes`` as a tuple."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.batch is not None and args.batch < 1:
        raise ValueError(f"--batch must be >= 1, got {args.batch}")
    return check_choices(
        tuple(m.strip() for m in args.modes.split(",") if m.strip()), ASSISTANCE_MODES, "--modes"
    )


def check_methods_and_scenes(args: argparse.Namespace) -> tuple[tuple[str, ...], list[str]]:
    """``--methods`` and ``--env-id`` checked: (methods, env ids); a ValueError names the bad one."""
    methods = check_methods(tuple(m.strip() for m in args.methods.split(",") if m.strip()))
    from pvf_gym import ENV_ID

    env_ids = [check_env_id(e.strip()) for e in (args.env_id or [ENV_ID])]
    if len(set(env_ids)) != len(env_ids):
        raise ValueError(f"repeated --env-id in {env_ids}")
    return methods, env_ids


def run_with_progress(
    jobs: Sequence[Any], specs: Sequence[OperatorSpec], args: argparse.Namespace
) -> tuple[bool, float, int]:
    """Run ``jobs`` on ``args.backend`` with a progress bar: (complete, seconds, episodes
    already done before). A backend that cannot start is a usage error (exit status 2)."""
    from tqdm import tqdm

    from pvf_gym.benchmark.results import EpisodeFile
    from pvf_gym.benchmark.runner import run_jobs

    already = 0
    for job in jobs:
        if (job.out / "episodes.csv").exists():
            existing = EpisodeFile(job.out / "episodes.csv")
            already += len(existing.done() & {s.key for s in job.design})
            existing.close()
    total = sum(len(job.design) for job in jobs)
    bar = tqdm(total=total, initial=already, unit="episode", desc=args.command,
               disable=args.no_progress)  # fmt: skip
    start = time.perf_counter()
    try:
        complete, _ = run_jobs(jobs, specs, args.workers, bar.update, args.backend,
                               args.ray_address, batch_of(args))  # fmt: skip
    except BackendError as exc:
        bar.close()
        _usage_error(str(exc))
    except EpisodeError as exc:
        bar.close()
        debug = getattr(args, "debug", False)
        if debug:
            print(exc.failure.traceback, end="", file=sys.stderr)
        usage_error(f"pvf {args.command}", f"{exc}" + ("" if debug else " (--debug shows the traceback)"))
    except ValueError as exc:
        bar.close()
        usage_error(f"pvf {args.command}", str(exc))
    bar.close()
    return complete, time.perf_counter() - start, already


def check_scene_seeds(
    text: str | None, env_ids: Sequence[str], env_kwarg: Sequence[str]
) -> tuple[int, ...]:
    """``--scene-seeds`` as seeds (none without it); a ValueError names a bad value or env id."""
    if text is None:
        return ()
    from pvf_gym import SCENE_FAMILIES
    from pvf_gym.benchmark.family import parse_scene_seeds

    seeds = parse_scene_seeds(text)
    single = [e for e in env_ids if e not in SCENE_FAMILIES]
    if single:
        raise ValueError(f"--scene-seeds {text!r} needs a family --env-id ({', '.join(SCENE_FAMILIES)}); "
                         f"{', '.join(single)} is one scene")  # fmt: skip
    if any(t.partition("=")[0].strip() == "scene_seed" for t in env_kwarg):
        raise ValueError("give the scenes by --scene-seeds or by --env-kwarg scene_seed=K, not both")
    return seeds


def scene_runs(
    env_ids: Sequence[str], env_kwargs: dict[str, Any], seeds: Sequence[int]
) -> dict[str, tuple[str, dict[str, Any]]]:
    """Each run of the design: its label → (env id, env kwargs); one per scene seed if given."""
    if not seeds:
        return {e: (e, env_kwargs) for e in env_ids}
    return {f"{e} scene_seed={k}": (e, {**env_kwargs, "scene_seed": k}) for e in env_ids for k in seeds}


def run_folders(
    env_folders: dict[str, Path], scenes: dict[str, tuple[str, dict[str, Any]]]
) -> dict[str, Path]:
    """Each run's folder: its env id's, or ``scene_seed-<k>/`` below it for a family's scene."""
    from pvf_gym.benchmark.family import seed_folders

    folders = {}
    for key, (env_id, kwargs) in scenes.items():
        seed = kwargs.get("scene_seed") if key != env_id else None
        folder = env_folders[env_id]
        folders[key] = folder if seed is None else seed_folders(folder, [seed])[seed]
    return folders


def _usage_error(message: str) -> NoReturn:
    """A user error of this command (see :func:`pvf_gym.cli.errors.usage_error`)."""
    usage_error("pvf benchmark", message)


def run(args: argparse.Namespace) -> int:
    """Validate everything, run (or resume) the design, write and print the reports.

    The warning filters this run sets (in ``_run``) are restored when it returns.
    """
    with warnings.catch_warnings():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    """:func:`run`'s body."""
    from pvf_gym.benchmark.leaderboard import scene_label, write_leaderboard
    from pvf_gym.benchmark.outputs import write_outputs
    from pvf_gym.benchmark.pareto import write_pareto_figures
    from pvf_gym.benchmark.runner import write_json

    try:
        modes = check_counts_and_modes(args)
        methods, env_ids = check_methods_and_scenes(args)
        scene_seeds = check_scene_seeds(getattr(args, "scene_seeds", None), env_ids, args.env_kwarg)
        # No trained operator knows a generated scene, so a family's default is the people.
        args.operators = (METHODS_OPERATORS if scene_seeds and args.operators is None
                          else resolve_operators(args.operators, methods))  # fmt: skip
        specs = operator_specs(args.operators, args.users, args.seed,
                               check_change_of_mind(args.change_of_mind))  # fmt: skip
        env_kwargs = parse_env_kwargs(args.env_kwarg)
        check_backend(args.backend, args.ray_address)
    except ValueError as exc:
        _usage_error(str(exc))
    from pvf_gym.benchmark.runner import check_env, check_operators_on_env
    from pvf_gym.envs.tasks import GuideNamingWarning

    scenes = scene_runs(env_ids, env_kwargs, scene_seeds)
    scene_tasks: dict[str, tuple[str, ...]] = {}
    try:
        for key, (env_id, kwargs) in scenes.items():
            scene_tasks[key] = check_env(kwargs, modes[0], env_id, methods[0])
            # The first env showed the user any warning about their library; every env
            # built after it in this run (checks, in-process episodes) is of the same library.
            warnings.filterwarnings("ignore", category=GuideNamingWarning)
            for method in methods if "multi" in modes else ():
                check_env(kwargs, "multi", env_id, method)
    except ValueError as exc:
        _usage_error(str(exc))
    first_env, first_kwargs = next(iter(scenes.values()))
    from pvf_gym.benchmark.users import (
        USERS_FILE,
        operator_parameters,
        reliance_groups,
        write_users,
    )

    try:
        built = check_operators_on_env(
            specs, first_kwargs, modes[0], next(iter(scene_tasks.values()))[0], first_env, methods[0]
        )
    except ValueError as exc:
        _usage_error(str(exc))
    user_params = [operator_parameters(op) for op in built]
    designs: dict[str, tuple[tuple[str, ...], list[EpisodeSpec]]] = {}
    for key, env_tasks in scene_tasks.items():
        try:
            tasks = (
                env_tasks
                if args.tasks is None
                else check_choices(
                    tuple(t.strip() for t in args.tasks.split(",") if t.strip()), env_tasks,
                    "--tasks" if len(scenes) == 1 else f"--tasks of {key}",
                )
            )  # fmt: skip
            designs[key] = (tasks, make_design(specs, tasks, modes, args.episodes, args.seed,
                                               all_tasks=env_tasks, methods=methods))  # fmt: skip
        except ValueError as exc:
            _usage_error(f"{exc} (the tasks are the guides' names)")

    args.by = resolve_by(args.by, specs)
    out = args.out or Path("runs") / f"benchmark-{dt.datetime.now():%Y%m%d-%H%M%S}"
    env_folders = scene_folders(out, env_ids)
    folders = run_folders(env_folders, scenes)
    try:
        for key, folder in folders.items():
            previous = previous_design(folder / "design.json")
            if previous is not None:
                check_same_env_kwargs(previous, scenes[key][1], str(folder))
                check_same_scene(previous, scenes[key][0], str(folder))
    except ValueError as exc:
        _usage_error(str(exc))
    from pvf_gym.benchmark.runner import Job

    jobs = []
    for key, folder in folders.items():
        tasks, design = designs[key]
        env_id, kwargs = scenes[key]
        folder.mkdir(parents=True, exist_ok=True)
        write_json(folder / "design.json",
                   design_record(args, specs, tasks, modes, kwargs, design, env_id, methods))  # fmt: skip
        write_users(folder / USERS_FILE, specs, user_params)
        jobs.append(Job(folder, design, kwargs, env_id))

    complete, seconds, already = run_with_progress(jobs, specs, args)
    if not complete:
        print(
            f"stopped: {out}/**/episodes.csv keep the finished episodes; rerun the same command to resume"
        )
        return 130
    groups = operator_groups(specs) if args.by == "operator" else None
    verbose = getattr(args, "verbose", False)
    if args.by == "reliance":
        rated = {s.name: p for s, p in zip(specs, user_params, strict=True)}
        groups = reliance_groups(rated, operator_groups(specs))
    for key, folder in folders.items():
        tasks = designs[key][0]
        env_id, kwargs = scenes[key]
        named = key if scene_seeds else scene_label(env_id, kwargs)
        scene = f" on {named}" if len(scenes) > 1 or named != env_id else ""
        title = (
            f"pvf benchmark{scene}: {_count(len(specs), 'operator')} × {_count(len(tasks), 'task')} × "
            f"{_count(len(modes), 'mode')} × {_count(args.episodes, 'episode')}"
        )
        table = write_outputs(
            folder, args.seed, title, groups=groups, verbose=verbose, by=args.by
        )
        if len(scenes) == 1:
            print(table)
    if scene_seeds:
        from pvf_gym.benchmark.family import write_family

        for env_id, folder in env_folders.items():
            family = {scenes[k][1]["scene_seed"]: f for k, f in folders.items() if scenes[k][0] == env_id}
            print(write_family(folder, family, env_id, env_kwargs, command_line()))

    labelled = {key if scene_seeds else scene_label(scenes[key][0], scenes[key][1]): folder
                for key, folder in folders.items()}  # fmt: skip
    # The leaderboard and its figures are always per operator group: people are not
    # averaged with a trained policy, whatever --by does to table.md.
    board = write_leaderboard(out / "leaderboard.md", labelled, methods, command_line(),
                              operator_groups(specs))  # fmt: skip
    write_pareto_figures(labelled, methods, operator_groups(specs))
    if len(folders) > 1 or len(methods) > 1:
        print(board)
    workers = (
        _count(args.workers or os.cpu_count() or 1, "worker")
        if args.workers or args.backend != "ray"
        else "all workers"
    )
    total = sum(len(job.design) for job in jobs)
    print(
        f"{total - already} episodes run in {seconds:.1f} s with {workers} "
        f"({args.backend}, {describe_batch(args)}); outputs in {out}/"
    )
    if not verbose:
        where = out / "table.md" if len(folders) == 1 else f"{out}/**/table.md"
        print(f"statistics (paired comparisons, mixed models) in {where} and "
              "stats.json; figure.png, pareto.png, summary.json, episodes.csv beside them (--verbose "
              "prints them here)")  # fmt: skip
    return 0
