"""``pvf sweep``: the benchmark over a grid of env kwargs, on either backend, resumable.

    pvf sweep --param k=300,700,1500 --param b=20,50 --param energy_tank=false,true \
        --operators population --out runs/sweep_gains
    pvf sweep --param k=300,700 --backend ray --ray-address auto --out runs/sweep_k
    pvf sweep --methods escape --param assistance_params.escape_factor=100,150 \
        --env-id pvf_gym/Fork-v0 --out runs/sweep_escape

Every flag of ``pvf benchmark`` means the same here; ``--param KEY=V1,V2,...`` (repeatable)
names a ``CupboardEnv`` keyword and its values, parsed like ``--env-kwarg`` values;
``KWARG.KEY`` sweeps one entry of a dict-valued keyword, e.g. a method's parameter
``assistance_params.escape_factor`` (given to the "multi" envs only). A sweep runs one
``--methods`` method and one ``--env-id`` scene. All
points' episodes go to one set of workers, so the start-up is paid once; each point is a
benchmark run of its own under ``OUT/points/`` (see :mod:`pvf_gym.benchmark.sweep`).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pvf_gym.benchmark.design import check_choices, check_env_kwargs, make_design, nest_dotted
from pvf_gym.cli.benchmark import (
    _count,
    add_design_arguments,
    check_backend,
    check_counts_and_modes,
    check_methods_and_scenes,
    check_same_env_kwargs,
    design_record,
    operator_groups,
    operator_specs,
    parse_env_kwargs,
    parse_value,
    previous_design,
    resolve_by,
    run_with_progress,
)
from pvf_gym.cli.errors import usage_error


def add_parser(sub: Any) -> None:
    """Register the ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="the benchmark over a grid of env kwargs: one table, figures per parameter",
        description="Run the benchmark's design at every point of a grid of env kwargs "
        "(--param KEY=V1,V2,..., repeatable), on either backend, resumable; one table over "
        "the points and a figure per parameter.",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        required=True,
        metavar="KEY=V1,V2,...",
        help="a CupboardEnv keyword and the values to sweep (parsed as in --env-kwarg); "
        "repeatable, the grid is every combination",
    )
    add_design_arguments(p, "population")
    p.set_defaults(func=run)


def parse_params(tokens: Sequence[str], fixed: dict[str, Any]) -> dict[str, list[Any]]:
    """``--param`` flags as {key: values}; errors name the flag and what is valid."""
    params: dict[str, list[Any]] = {}
    for token in tokens:
        key, sep, raw = token.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--param {token!r} must be KEY=V1,V2,...")
        if key in params:
            raise ValueError(f"--param {key!r} given twice; give all its values in one flag")
        head = key.partition(".")[0]
        inner = fixed.get(head)
        if key in fixed or (
            head != key and isinstance(inner, dict) and key.partition(".")[2] in inner
        ):
            raise ValueError(f"--param {key!r} is also an --env-kwarg; give it in one of them")
        try:
            check_env_kwargs({key: None})
        except ValueError as exc:
            raise ValueError(f"--param {token!r}: {exc}") from exc
        values = [parse_value(v.strip()) for v in raw.split(",") if v.strip()]
        if not values:
            raise ValueError(f"--param {token!r} has no values; write KEY=V1,V2,...")
        if len({json.dumps(v) for v in values}) != len(values):
            raise ValueError(f"--param {token!r} repeats a value")
        params[key] = values
    return params


def run(args: argparse.Namespace) -> int:
    """Validate every point, run all missing episodes, write each point's and the sweep's reports."""
    from pvf_gym.benchmark.outputs import write_outputs
    from pvf_gym.benchmark.runner import Job, check_env, check_operators_on_env
    from pvf_gym.benchmark.sweep import (
        check_same_grid,
        grid_points,
        point_folder,
        point_label,
        sweep_record,
        write_sweep_outputs,
    )
    from pvf_gym.benchmark.users import (
        USERS_FILE,
        operator_parameters,
        reliance_groups,
        write_users,
    )
    from pvf_gym.files import write_json_atomic

    try:
        modes = check_counts_and_modes(args)
        methods, env_ids = check_methods_and_scenes(args)
        if len(methods) > 1 or len(env_ids) > 1:
            raise ValueError(
                "pvf sweep runs one --methods method on one --env-id scene; compare several "
                "with pvf benchmark --methods/--env-id"
            )
        env_id = env_ids[0]
        specs = operator_specs(args.operators, args.users, args.seed)
        fixed = parse_env_kwargs(args.env_kwarg)
        params = parse_params(args.param, fixed)
        check_backend(args.backend, args.ray_address)
        points = grid_points(params)
        kwargs = [nest_dotted({**fixed, **point}) for point in points]
        env_tasks = [check_env(k, modes[0], env_id, methods[0]) for k in kwargs]
        if "multi" in modes:
            for k in kwargs:
                check_env(k, "multi", env_id, methods[0])
        built = check_operators_on_env(
            specs, kwargs[0], modes[0], env_tasks[0][0], env_id, methods[0]
        )
        designs = []
        for point, tasks in zip(points, env_tasks, strict=True):
            chosen = (
                tasks
                if args.tasks is None
                else check_choices(
                    tuple(t.strip() for t in args.tasks.split(",") if t.strip()), tasks,
                    f"--tasks at {point_label(point)}",
                )
            )  # fmt: skip
            designs.append((chosen, make_design(specs, chosen, modes, args.episodes, args.seed,
                                                all_tasks=tasks, methods=methods)))  # fmt: skip
    except ValueError as exc:
        usage_error("pvf sweep", str(exc))

    user_params = [operator_parameters(op) for op in built]
    args.by = resolve_by(args.by, specs)
    out = args.out or Path("runs") / f"sweep-{dt.datetime.now():%Y%m%d-%H%M%S}"
    folders = [point_folder(i, p) for i, p in enumerate(points)]
    record = sweep_record(params, fixed, folders, env_id, methods[0])
    jobs = [Job(out / "points" / f, d, k, env_id)
            for f, (_, d), k in zip(folders, designs, kwargs, strict=True)]  # fmt: skip
    try:
        previous = previous_design(out / "sweep.json")
        if previous is not None:
            check_same_grid(previous, record, out)
        for job in jobs:
            before = previous_design(job.out / "design.json")
            if before is not None:
                check_same_env_kwargs(before, job.env_kwargs, str(job.out))
    except ValueError as exc:
        usage_error("pvf sweep", str(exc))
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "sweep.json", record)
    for job, (tasks, design) in zip(jobs, designs, strict=True):
        job.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(
            job.out / "design.json",
            design_record(args, specs, tasks, modes, job.env_kwargs, design, env_id, methods),
        )
        write_users(job.out / USERS_FILE, specs, user_params)

    complete, seconds, already = run_with_progress(jobs, specs, args)
    if not complete:
        print(f"stopped: {out}/points/*/episodes.csv keep the finished episodes; "
              "rerun the same command to resume")  # fmt: skip
        return 130
    groups = operator_groups(specs) if args.by == "operator" else None
    if args.by == "reliance":
        rated = {s.name: p for s, p in zip(specs, user_params, strict=True)}
        groups = reliance_groups(rated, operator_groups(specs))
    for job, point, (tasks, _) in zip(jobs, points, designs, strict=True):
        title = (
            f"pvf sweep at {point_label(point)}: {_count(len(specs), 'operator')} × "
            f"{_count(len(tasks), 'task')} × {_count(len(modes), 'mode')} × "
            f"{_count(args.episodes, 'episode')}"
        )
        write_outputs(job.out, args.seed, title, groups=groups, by=args.by)
    title = (
        f"pvf sweep: {_count(len(points), 'point')} × {_count(len(specs), 'operator')} × "
        f"{_count(len(modes), 'mode')} × {_count(args.episodes, 'episode')}"
    )
    print(write_sweep_outputs(out, record, title))
    total = sum(len(job.design) for job in jobs)
    print(f"{total - already} episodes run in {seconds:.1f} s ({args.backend}); outputs in {out}/")
    return 0
