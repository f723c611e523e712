"""One benchmark worker: its vector envs and operators, built once, and the episodes it runs.

A worker (:class:`EpisodeWorker`, one per process on either backend of
:mod:`pvf_gym.benchmark.backends`) pins BLAS and torch to one thread, builds a vector env
per (job, env group, copies) and an operator per (name, job, copy), and runs the chunks of
episodes it is sent ``batch`` at a time (:mod:`pvf_gym.benchmark.batch`). The driver cuts the
design into those chunks (:func:`batch_order`). What comes back is a row per episode, or an
:class:`EpisodeFailure` that says where an episode raised.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode

from pvf_gym import ENV_ID
from pvf_gym.benchmark.batch import OperatorSet, env_group, run_batch
from pvf_gym.benchmark.design import EpisodeSpec, OperatorSpec, make_kwargs
from pvf_gym.benchmark.episode import EpisodeLog, run_episode
from pvf_gym.benchmark.measures import episode_measures
from pvf_gym.benchmark.operator import bind_operator
from pvf_gym.benchmark.origin import dependency_origin
from pvf_gym.benchmark.results import EpisodeKey
from pvf_gym.envs.tasks import GuideNamingWarning

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")

WorkItem = tuple[int, EpisodeSpec]
"""An episode to run: the index of its job (env-kwargs set, output folder) and its spec."""
WorkResult = tuple[int, EpisodeKey, dict[str, Any]]
"""A finished episode: its job index, its key and its ``episodes.csv`` row."""


@dataclass(frozen=True)
class EpisodeFailure:
    """What a worker sends back in place of a row when an episode raised.

    A plain record of strings and numbers rather than the exception itself: any exception
    of a user's operator crosses a process pool or Ray intact this way (a custom class need
    not unpickle in the driver, and Ray does not wrap it in its own error), and the driver
    can say in one line which episode failed, where and how. ``step`` is the env step whose
    action was being computed or applied (1 = the first), 0 in ``reset``, None while
    building the operator or the env; ``source`` is ``"operator"`` or ``"env"``.
    """

    job: int
    operator: str
    task: str
    mode: str
    episode: int
    seed: int
    step: int | None
    source: str
    error_type: str
    message: str
    traceback: str
    caller: str = ""
    """When a dependency raised: the project's (or user's) function that called it."""
    dependency: str = ""
    """When a dependency raised: its module (``scipy.interpolate``)."""

    def describe(self) -> str:
        """One line: who raised what, in which episode and at which step.

        An exception from inside a dependency is prefixed by the caller that was running
        (see :mod:`pvf_gym.benchmark.origin`), since the dependency's words rarely say what
        the project was doing.
        """
        what = f"{self.error_type}: {' '.join(self.message.split())}".rstrip(": ")
        who = (f"operator {self.operator!r}" if self.source == "operator"
               else f"the env (with operator {self.operator!r})")  # fmt: skip
        when = ("while being built" if self.step is None
                else "in reset" if self.step == 0 else f"at step {self.step}")  # fmt: skip
        said = " ".join(self.message.split())
        did = (f", in {self.caller}, got {self.error_type} from {self.dependency} ({said})"
               if self.caller else f" raised {what}")  # fmt: skip
        return (f"{who}{did} {when} of task {self.task!r}, mode {self.mode!r}, "
                f"episode {self.episode} (seed {self.seed})")  # fmt: skip


class EpisodeError(RuntimeError):
    """An episode raised inside a worker: :meth:`EpisodeFailure.describe` plus where the
    finished episodes are. A user's error (their operator, their env kwargs), reported on one
    line; ``failure`` keeps the worker's traceback for ``--debug``."""

    def __init__(self, failure: EpisodeFailure, kept: str | None = None) -> None:
        self.failure = failure
        tail = (f"; the finished episodes are kept in {kept}: rerun the same command to "
                "resume") if kept else ""  # fmt: skip
        super().__init__(failure.describe() + tail)


class _Watched:
    """An operator that knows the step it is at and whether the error was its own.

    Wraps the user's operator for one episode: counts the calls (the env step each action
    is for) and flags when an exception leaves the operator rather than the env.
    """

    def __init__(self, operator: Any) -> None:
        self.operator = operator
        self.step = 0
        self.inside = False

    def reset(self, seed: int | None = None) -> None:
        self.step = 0
        self.inside = True
        self.operator.reset(seed=seed)
        self.inside = False

    def __call__(self, obs: Any, info: dict[str, Any]) -> Any:
        self.step += 1
        self.inside = True
        action = self.operator(obs, info)
        self.inside = False
        return action

    @property
    def intent(self) -> Any:
        """The wrapped operator's ``intent``: the measures judge the guides against it."""
        return getattr(self.operator, "intent", None)


def pin_threads() -> None:
    """One BLAS and one torch thread in this process: on 2 cores, more threads only fight.

    Measured here: the EM fit of a guide library ran 12× slower with BLAS's default pool
    competing with the other workers. torch is pinned only if it is already imported: a
    later import reads ``OMP_NUM_THREADS`` (set here) for its pool, and importing it only
    to pin it cost each worker about 2 s of its start-up, for scripted operators that
    never use it.
    """
    for var in THREAD_VARS:
        os.environ[var] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


class EpisodeWorker:
    """The state one worker keeps for its whole life: envs and operators, built once each.

    ``env_kwargs`` holds one dict per job and ``env_ids`` its env id (default all
    ``pvf_gym/Cupboard-v0``). Episodes run ``batch`` at a time through the native vector
    env (:mod:`pvf_gym.benchmark.batch`), one per (job, env group, copies); an env id
    without a vector entry point runs one episode at a time in its single env, keyed by
    (job, mode, method). An operator is keyed by (name, job, copy): it is bound to its job's
    env (:func:`~.operator.bind_operator`, the env's ``max_force``, ``dt`` and tasks, which
    the modes share) and resets with each episode's seed; a batch operator needs only copy 0.
    ``search_path`` is the driver's current folder, put on ``sys.path`` so that a
    ``my_ops:make`` beside the user imports in a worker whose own folder is elsewhere
    (Ray starts its workers in a session folder). ``remote``: this is a worker process of
    its own (pool or Ray), which leaves the user-facing env warnings to the driver.
    """

    def __init__(
        self,
        operators: Sequence[OperatorSpec],
        env_kwargs: Sequence[dict[str, Any]],
        search_path: str | None = None,
        env_ids: Sequence[str] | None = None,
        remote: bool = False,
        batch: int = 1,
    ) -> None:
        pin_threads()
        if remote:
            # The driver built these envs first and showed the user this warning once.
            warnings.filterwarnings("ignore", category=GuideNamingWarning)
        if search_path and search_path not in sys.path and os.path.isdir(search_path):
            sys.path.insert(0, search_path)
        if int(batch) < 1:
            raise ValueError(f"batch={batch!r} must be >= 1")
        self.batch = int(batch)
        self.specs = {s.name: s for s in operators}
        self.env_kwargs = [dict(k) for k in env_kwargs]
        self.env_ids = list(env_ids) if env_ids is not None else [ENV_ID] * len(self.env_kwargs)
        self.envs: dict[tuple[int, str, str], Any] = {}
        self.vecs: dict[tuple[int, str, int], Any] = {}
        self.ops: dict[tuple[str, int, int], Any] = {}
        self.ready_at = 0.0

    def warm_up(self, item: WorkItem) -> tuple[int, float]:
        """Build the env and operator of ``item``; (pid, the wall-clock time it was done).

        Called before the first episode, so that the start-up cost (a fresh interpreter,
        imports, compiled code, the first env) is measured apart from the episodes, as
        that time minus the time the driver asked for the worker; a second call changes
        nothing.
        """
        if not self.ready_at:
            job, spec = item
            self._operator(spec.user, job, 0)
            self.ready_at = time.time()
        return os.getpid(), self.ready_at

    def vectorised(self, job: int) -> bool:
        """Whether job ``job``'s env id has a vector entry point (else one episode at a time)."""
        return gym.spec(self.env_ids[job]).vector_entry_point is not None

    def _env(self, job: int, mode: str, method: str = "") -> Any:
        env = self.envs.get((job, mode, method))
        if env is None:
            env = gym.make(self.env_ids[job], **make_kwargs(self.env_kwargs[job], mode, method))
            self.envs[(job, mode, method)] = env
        return env

    def _vector(self, job: int, spec: EpisodeSpec, n: int) -> Any:
        """The vector env of ``n`` copies for ``spec``'s env group in job ``job``."""
        group = env_group(self.env_kwargs[job], spec.mode, spec.method)
        vec = self.vecs.pop((job, group, n), None)
        if vec is None:
            while len(self.vecs) >= MAX_VECTOR_ENVS:
                self.vecs.pop(next(iter(self.vecs))).close()
            kwargs = make_kwargs(self.env_kwargs[job], spec.mode, spec.method)
            kwargs.pop("assistance")
            vec = gym.make_vec(self.env_ids[job], num_envs=n, vectorization_mode="vector_entry_point",
                               autoreset_mode=AutoresetMode.DISABLED, num_threads=1, **kwargs)  # fmt: skip
        self.vecs[(job, group, n)] = vec  # the most recently used last
        return vec

    def _bind_env(self, job: int) -> Any:
        """The env an operator of job ``job`` is bound to: any of the job's envs (same settings)."""
        for (j, _, _), vec in self.vecs.items():
            if j == job:
                return vec.unwrapped.envs[0]
        for (j, _, _), env in self.envs.items():
            if j == job:
                return env
        return self._env(job, "none")

    def _operator(self, name: str, job: int, copy: int) -> Any:
        op = self.ops.get((name, job, copy))
        if op is None:
            op = self.specs[name].build()
            bind_operator(op, self._bind_env(job))
            self.ops[(name, job, copy)] = op
        return op

    def run(self, item: WorkItem) -> WorkResult | EpisodeFailure:
        """Run one episode and return its row, or an :class:`EpisodeFailure` if it raised."""
        return self.run_many([item])[0]

    def run_many(self, items: Sequence[WorkItem]) -> list[WorkResult | EpisodeFailure]:
        """Run a chunk of episodes and return their rows, in the order they ended, up to a failure.

        The items are taken by (job, env group, operator), in order of first appearance;
        each such group runs ``batch`` episodes at a time (:func:`~.batch.run_batch`). Any
        exception of the operator or the env (Ctrl-C aside) is caught here, in the worker,
        with its step and traceback, so every backend reports it the same way.
        """
        results: list[WorkResult | EpisodeFailure] = []
        for job, specs in _partitions(items, self.env_kwargs):
            if self.vectorised(job):
                failure = self._run_batched(job, specs, results)
            else:
                failure = next((f for f in (self._run_single(job, s, results) for s in specs)
                                if f is not None), None)  # fmt: skip
            if failure is not None:
                results.append(failure)
                break
        return results

    def _run_batched(
        self, job: int, specs: list[EpisodeSpec], results: list[WorkResult | EpisodeFailure]
    ) -> EpisodeFailure | None:
        first = specs[0]
        source = "env"
        try:
            vec = self._vector(job, first, min(self.batch, len(specs)))
            source = "operator"
            operators = OperatorSet(vec.unwrapped.num_envs,
                                    lambda k: self._operator(first.user, job, k))  # fmt: skip
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - a user's code may raise anything
            return _failure(job, first, None, source, exc)

        def finished(spec: EpisodeSpec, log: EpisodeLog) -> None:
            results.append((job, spec.key, _row(spec, log)))

        capacity = (vec.unwrapped.max_episode_steps or DEFAULT_CAPACITY) + 1
        stop = run_batch(vec, specs, operators, finished, capacity)
        if stop is None:
            return None
        return _failure(job, stop.spec, stop.step, stop.source, stop.exc)

    def _run_single(
        self, job: int, spec: EpisodeSpec, results: list[WorkResult | EpisodeFailure]
    ) -> EpisodeFailure | None:
        """One episode in the single env (an env id without a vector entry point)."""
        watched: _Watched | None = None
        source = "env"
        try:
            env = self._env(job, spec.mode, spec.method)
            source = "operator"
            watched = _Watched(self._operator(spec.user, job, 0))
            source = "episode"
            log = run_episode(env, watched, seed=spec.seed, task=spec.task)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - a user's code may raise anything
            if source == "episode":
                source = "operator" if watched is not None and watched.inside else "env"
            return _failure(job, spec, None if watched is None else watched.step, source, exc)
        results.append((job, spec.key, _row(spec, log)))
        return None


MAX_VECTOR_ENVS = 3
"""Vector envs a worker keeps built (the most recent); older ones are closed, so a worker's
memory stays bounded however many env groups and jobs (sweep points) a run has."""
DEFAULT_CAPACITY = 10_000
"""Steps recorded per episode of an env id registered without ``max_episode_steps``."""


def _partitions(
    items: Sequence[WorkItem], env_kwargs: Sequence[dict[str, Any]]
) -> list[tuple[int, list[EpisodeSpec]]]:
    """``items`` split by (job, env group, operator), in order of first appearance.

    Ordered by (job, env group) first, so a worker taking the chunks in turn needs few of
    its vector envs at a time (:data:`MAX_VECTOR_ENVS`).
    """
    groups: dict[tuple[int, str], dict[str, list[EpisodeSpec]]] = {}
    for job, spec in items:
        users = groups.setdefault((job, env_group(env_kwargs[job], spec.mode, spec.method)), {})
        users.setdefault(spec.user, []).append(spec)
    return [(job, specs) for (job, _), users in groups.items() for specs in users.values()]


def batch_order(
    todo: Sequence[WorkItem], env_kwargs: Sequence[dict[str, Any]], batch: int, workers: int
) -> list[list[WorkItem]]:
    """``todo`` in chunks for the workers: each chunk one (job, env group, operator).

    A chunk holds up to :data:`CHUNK_BATCHES` batches, so a copy freed near the end of a
    batch is refilled from the same chunk, but there are at least two chunks per worker
    where the design allows, so the workers finish together. The order changes no row.
    """
    size = max(1, min(CHUNK_BATCHES * batch, -(-len(todo) // (2 * max(workers, 1)))))
    chunks: list[list[WorkItem]] = []
    for job, specs in _partitions(todo, env_kwargs):
        items = [(job, s) for s in specs]
        chunks += [items[i : i + size] for i in range(0, len(items), size)]
    return chunks


CHUNK_BATCHES = 4
"""Batches of episodes per chunk sent to a worker."""


def _row(spec: EpisodeSpec, log: EpisodeLog) -> dict[str, Any]:
    """The ``episodes.csv`` row of one finished episode."""
    return {"user": spec.user, "task": spec.task, "mode": spec.mode, "episode": spec.episode,
            "seed": spec.seed, **episode_measures(log, spec.mode), "method": spec.method}  # fmt: skip


def _failure(
    job: int, spec: EpisodeSpec, step: int | None, source: str, exc: BaseException
) -> EpisodeFailure:
    """The :class:`EpisodeFailure` of ``exc`` raised by ``source`` in ``spec``'s episode."""
    caller, dependency = dependency_origin(exc.__traceback__) or ("", "")
    return EpisodeFailure(
        job, spec.user, spec.task, spec.mode, spec.episode, spec.seed, step, source,
        type(exc).__name__, str(exc),
        "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
        caller, dependency,
    )  # fmt: skip
