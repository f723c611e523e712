"""Run benchmark designs over workers, appending each episode as it finishes.

Workers (:mod:`pvf_gym.benchmark.backends`, local processes or Ray actors) build their own
envs (one per env-kwargs set and mode) and operators (from
:class:`~pvf_gym.benchmark.design.OperatorSpec`), pin BLAS and torch to one thread, and
return one row per episode. The main process is the only writer of ``episodes.csv``.
Ctrl-C stops the workers and keeps every finished row; running the same command again
resumes, on either backend.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from pvf_gym import ENV_ID
from pvf_gym.benchmark.backends import (
    BACKENDS,
    BackendError,
    RayConnection,
    RunStats,
    connect_ray,
    run_local,
    run_ray,
)
from pvf_gym.benchmark.design import (
    DEFAULT_METHOD,
    EpisodeSpec,
    OperatorSpec,
    check_env_kwargs,
    format_env_kwargs,
    make_kwargs,
    resolve_factory,
)
from pvf_gym.benchmark.operator import check_operator
from pvf_gym.benchmark.results import EpisodeFile, EpisodeKey
from pvf_gym.benchmark.worker import THREAD_VARS, EpisodeError, EpisodeFailure, pin_threads
from pvf_gym.files import write_json_atomic

__all__ = ["DEFAULT_BATCH", "THREAD_VARS", "EpisodeError", "Job", "check_env", "pin_threads",
           "run_design", "run_jobs"]  # fmt: skip

DEFAULT_BATCH = 16
"""Episodes a worker steps at once when ``--batch`` is not given: where the episode rate of
one worker stops growing (``scripts/bench_benchmark.py`` measures it)."""


def check_operators(operators: Sequence[OperatorSpec]) -> None:
    """Import every factory now, so a typo fails before any episode runs."""
    for spec in operators:
        resolve_factory(spec.factory)


def check_operators_on_env(
    operators: Sequence[OperatorSpec],
    env_kwargs: dict[str, Any],
    mode: str,
    task: str,
    env_id: str = ENV_ID,
    method: str = "",
) -> list[Any]:
    """Build every operator once here, bind it and step it on a reset env; the operators built.

    An OperatorError if one fails.

    The env has already passed :func:`check_env`. Done in the main process before any
    worker starts, so a factory that raises or returns no operator is one line naming
    the operator, not a traceback from each worker.
    """
    env = gym.make(env_id, **make_kwargs(check_env_kwargs(env_kwargs), mode, method))
    try:
        return [check_operator(spec.name, spec.build, env, task) for spec in operators]
    finally:
        env.close()


def check_env(
    env_kwargs: dict[str, Any], mode: str, env_id: str = ENV_ID, method: str = ""
) -> tuple[str, ...]:
    """Build one env with ``env_kwargs`` now and return its tasks; a bad value fails here.

    ``env_id`` is the registered env, ``method`` the assistance method of a "multi" env
    (a bad method or ``assistance_params`` fails here too).

    The tasks are the env's (its guides' names), so the design can be made from them.

    Otherwise the error would surface in every worker, after the pool has started, as a
    traceback from another process. The env's own message is kept, since it names the
    value, but on one line (MuJoCo's XML errors span several) and without the suffix
    Gymnasium appends to a TypeError, which repeats the kwargs.
    """
    kwargs = check_env_kwargs(env_kwargs)
    try:
        env = gym.make(env_id, **make_kwargs(kwargs, mode, method))
    except (ValueError, TypeError, OSError) as exc:
        message = str(exc).split(" was raised from the environment creator")[0]
        which = f" with --methods entry {method!r}" if method not in ("", DEFAULT_METHOD) else ""
        raise ValueError(
            f"{env_id}{which} rejects the env kwargs {format_env_kwargs(kwargs)}: "
            + " ".join(message.split())
        ) from exc
    tasks = tuple(env.unwrapped.tasks)
    env.close()
    return tasks


def write_json(path: Path, payload: Any) -> None:
    """Write JSON atomically (see :mod:`pvf_gym.files`)."""
    write_json_atomic(path, payload)


@dataclass(frozen=True)
class Job:
    """One design to run into one folder with one set of env kwargs (a sweep has many)."""

    out: Path
    design: list[EpisodeSpec]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    env_id: str = ENV_ID


def run_design(
    out: Path,
    design: list[EpisodeSpec],
    operators: Sequence[OperatorSpec],
    workers: int,
    env_kwargs: dict[str, Any] | None = None,
    on_episode: Callable[[], None] | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    batch: int = DEFAULT_BATCH,
) -> bool:
    """Run the episodes of ``design`` not yet in ``out/episodes.csv``; True when all are done.

    ``env_kwargs`` go to every env of every worker, in every mode; the keys the
    benchmark sets itself are refused (:func:`~pvf_gym.benchmark.design.check_env_kwargs`).
    ``on_episode`` is called after each finished episode (for a progress bar). A
    KeyboardInterrupt cancels the pending episodes, keeps the finished rows and returns
    False. An exception inside an episode (the operator's or the env's, any type) stops the
    run the same way and is raised as one :class:`EpisodeError` naming the operator, task,
    mode, episode, seed and step. ``backend`` is ``local`` or ``ray`` (see :mod:`pvf_gym.benchmark.backends`).
    ``batch``: episodes each worker steps at once (:mod:`pvf_gym.benchmark.batch`).
    """
    done, _ = run_jobs([Job(out, design, env_kwargs or {})], operators, workers, on_episode,
                       backend, ray_address, batch)  # fmt: skip
    return done


def run_jobs(
    jobs: Sequence[Job],
    operators: Sequence[OperatorSpec],
    workers: int | None,
    on_episode: Callable[[], None] | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    batch: int = DEFAULT_BATCH,
) -> tuple[bool, RunStats]:
    """Run every job's missing episodes on one set of workers; (all complete, the stats).

    Each job keeps its own resumable ``episodes.csv``, checked against its design before
    any worker starts; the workers serve all jobs, so a sweep pays the start-up once.
    ``workers`` None means all local cores, or every CPU of the Ray cluster. When every
    episode of a job is in, its file is rewritten in design order: the bytes then depend
    only on the design and seed, not on the backend, the workers' timing or ``batch``, the
    episodes each worker steps at once through the native vector env.
    """
    if int(batch) < 1:
        raise ValueError(f"--batch {batch} must be >= 1")
    if backend not in BACKENDS:
        raise BackendError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers={workers} must be >= 1")
    if backend == "local" and ray_address:
        raise BackendError(f"--ray-address {ray_address!r} needs --backend ray")
    connection = connect_ray(ray_address, workers) if backend == "ray" else None
    try:
        return _run_jobs(jobs, operators, workers, on_episode, connection, int(batch))
    finally:
        if connection is not None:
            connection.close()


def _run_jobs(
    jobs: Sequence[Job],
    operators: Sequence[OperatorSpec],
    workers: int | None,
    on_episode: Callable[[], None] | None,
    connection: RayConnection | None,
    batch: int,
) -> tuple[bool, RunStats]:
    check_operators(operators)
    kwargs = [check_env_kwargs(job.env_kwargs) for job in jobs]
    env_ids = [job.env_id for job in jobs]
    files: list[EpisodeFile] = []
    todo: list[tuple[int, EpisodeSpec]] = []
    try:
        for j, job in enumerate(jobs):
            job.out.mkdir(parents=True, exist_ok=True)
            results = EpisodeFile(job.out / "episodes.csv")
            files.append(results)
            stray = results.done() - {spec.key for spec in job.design}
            if stray:
                raise ValueError(
                    f"{job.out / 'episodes.csv'} holds episodes of another design "
                    f"(e.g. {sorted(stray)[0]}); rerun with the same flags or use another "
                    "--out folder"
                )
            todo += [(j, spec) for spec in job.design if spec.key not in results.done()]

        def record(result: tuple[int, EpisodeKey, dict[str, Any]] | EpisodeFailure) -> None:
            if isinstance(result, EpisodeFailure):
                raise EpisodeError(result, str(files[result.job].path))
            j, key, row = result
            files[j].append(key, row)
            if on_episode:
                on_episode()

        if connection is None:
            n = workers or os.cpu_count() or 1
            stats = RunStats("local", n)
            try:
                stats = run_local(todo, operators, kwargs, n, record, env_ids, batch)
            except KeyboardInterrupt:
                return False, stats
        else:
            n = workers or connection.cpus()
            stats = RunStats("ray", n)
            try:
                stats = run_ray(todo, operators, kwargs, n, record, connection, env_ids, batch)
            except KeyboardInterrupt:
                return False, stats
        complete = True
        for job, results in zip(jobs, files, strict=True):
            keys = [spec.key for spec in job.design]
            if results.done() >= set(keys):
                results.rewrite_in_order(keys)
            else:
                complete = False
        return complete, stats
    finally:
        for results in files:
            results.close()
