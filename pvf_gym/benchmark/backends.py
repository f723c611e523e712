"""Where the episodes of a benchmark run: a local process pool or Ray, same rows either way.

Both backends run the same :class:`EpisodeWorker`, a long-lived object per worker process
that pins BLAS and torch to one thread, builds each env (one per env-kwargs set and mode)
and each operator once, and then runs episode after episode on them. Only the episode
specs go out and only the finished rows come back; the main process stays the only
writer of ``episodes.csv``, and its rows are the same bytes on either backend because
each episode is a pure function of its spec (seeded operator, seeded env, one thread).

* ``local``: a ``spawn`` :class:`~concurrent.futures.ProcessPoolExecutor` whose
  initializer builds the worker; ``2 × workers`` episodes in flight.
* ``ray``: one Ray actor per worker (``num_cpus=1``) on an existing cluster
  (``ray.init(address=...)``) or on a local Ray instance started here; episodes are sent
  in small chunks, since a Ray call costs about a millisecond on top of the episode's
  tens. Ray is an optional dependency (``pip install -e ".[ray]"``).

The start-up of a worker (a fresh interpreter, imports, loading the compiled code, the
first env) is paid once per worker, not per episode; every worker reports how long it took
(``RunStats.startup_s``), so scaling figures can separate it from the episode rate.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from pvf_gym import ENV_ID
from pvf_gym.benchmark.design import EpisodeSpec, OperatorSpec
from pvf_gym.benchmark.episode import run_episode
from pvf_gym.benchmark.measures import episode_measures
from pvf_gym.benchmark.results import EpisodeKey

BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = 'pip install -e ".[ray]"'
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")

WorkItem = tuple[int, EpisodeSpec]
"""An episode to run: the index of its job (env-kwargs set, output folder) and its spec."""
WorkResult = tuple[int, EpisodeKey, dict[str, Any]]
"""A finished episode: its job index, its key and its ``episodes.csv`` row."""


class BackendError(ValueError):
    """A backend that cannot be used as asked (Ray missing, a bad address): a user error."""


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

    ``env_kwargs`` holds one dict per job; an env is keyed by (job, mode), an operator by
    its name (operators reset with each episode's seed, so one per name serves every job).
    ``search_path`` is the driver's current folder, put on ``sys.path`` so that a
    ``my_ops:make`` beside the user imports in a worker whose own folder is elsewhere
    (Ray starts its workers in a session folder).
    """

    def __init__(
        self,
        operators: Sequence[OperatorSpec],
        env_kwargs: Sequence[dict[str, Any]],
        search_path: str | None = None,
    ) -> None:
        pin_threads()
        if search_path and search_path not in sys.path and os.path.isdir(search_path):
            sys.path.insert(0, search_path)
        self.specs = {s.name: s for s in operators}
        self.env_kwargs = [dict(k) for k in env_kwargs]
        self.envs: dict[tuple[int, str], Any] = {}
        self.ops: dict[str, Any] = {}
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
            self._env(job, spec.mode)
            self._operator(spec.user)
            self.ready_at = time.time()
        return os.getpid(), self.ready_at

    def _env(self, job: int, mode: str) -> Any:
        env = self.envs.get((job, mode))
        if env is None:
            env = gym.make(ENV_ID, assistance=mode, **self.env_kwargs[job])
            self.envs[(job, mode)] = env
        return env

    def _operator(self, name: str) -> Any:
        op = self.ops.get(name)
        if op is None:
            op = self.specs[name].build()
            self.ops[name] = op
        return op

    def run(self, item: WorkItem) -> WorkResult:
        """Run one episode and return its row."""
        job, spec = item
        log = run_episode(
            self._env(job, spec.mode), self._operator(spec.user), seed=spec.seed, task=spec.task
        )
        row = {"user": spec.user, "task": spec.task, "mode": spec.mode, "episode": spec.episode,
               "seed": spec.seed, **episode_measures(log, spec.mode)}  # fmt: skip
        return job, spec.key, row

    def run_many(self, items: Sequence[WorkItem]) -> list[WorkResult]:
        """Run a chunk of episodes in order (one Ray call for several episodes)."""
        return [self.run(item) for item in items]


@dataclass
class RunStats:
    """What a backend measured: each worker's start-up (s, wall clock) and the episodes run."""

    backend: str
    workers: int
    startup_s: list[float] = field(default_factory=list)
    episodes: int = 0


OnResult = Callable[[WorkResult], None]


# ---------------------------------------------------------------------------- local
_LOCAL: dict[str, EpisodeWorker] = {}


def _local_init(
    operators: Sequence[OperatorSpec], env_kwargs: Sequence[dict[str, Any]], search_path: str
) -> None:
    _LOCAL["worker"] = EpisodeWorker(operators, env_kwargs, search_path)


def _local_warm_up(item: WorkItem) -> tuple[int, float]:
    return _LOCAL["worker"].warm_up(item)


def _local_run(item: WorkItem) -> WorkResult:
    return _LOCAL["worker"].run(item)


def run_local(
    todo: Sequence[WorkItem],
    operators: Sequence[OperatorSpec],
    env_kwargs: Sequence[dict[str, Any]],
    workers: int,
    on_result: OnResult,
) -> RunStats:
    """Run ``todo`` on ``workers`` local processes (in this process when ``workers`` is 1)."""
    stats = RunStats("local", workers)
    if not todo:
        return stats
    if workers == 1:
        worker = EpisodeWorker(operators, env_kwargs, os.getcwd())
        asked = time.time()
        stats.startup_s.append(worker.warm_up(todo[0])[1] - asked)
        for item in todo:
            on_result(worker.run(item))
            stats.episodes += 1
        return stats
    context = multiprocessing.get_context("spawn")
    asked = time.time()
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_local_init,
                               initargs=(list(operators), list(env_kwargs), os.getcwd()))  # fmt: skip
    try:
        # One warm-up per worker, most likely: the pool starts a process per submit until it
        # is full, and a process that takes two reports once (keyed by pid).
        warm = [pool.submit(_local_warm_up, todo[0]) for _ in range(workers)]
        stats.startup_s = [t - asked for t in dict(f.result() for f in warm).values()]
        pending: set[Future[WorkResult]] = set()
        queue = list(reversed(todo))
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                pending.add(pool.submit(_local_run, queue.pop()))
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                on_result(fut.result())
                stats.episodes += 1
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return stats


# ---------------------------------------------------------------------------- ray
LOOPBACK_ONLY = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's switch (read when ``ray`` is imported) that keeps a local instance on 127.0.0.1."""


def import_ray(local: bool) -> Any:
    """The ``ray`` module, or a BackendError saying how to install it.

    ``local``: the caller will start a local instance rather than join a cluster. Ray would
    bind that instance to the machine's network address and talk to itself through it;
    with ``LOOPBACK_ONLY=0`` set before the import (Ray's switch for laptops) it stays on
    127.0.0.1, as a one-machine instance should. Not for a cluster: a driver joining one
    must announce an address the other nodes can reach.
    """
    if local and "ray" not in sys.modules:
        os.environ.setdefault(LOOPBACK_ONLY, "0")
    try:
        import ray
    except ImportError as exc:
        raise BackendError(
            f"--backend ray needs the optional dependency ray ({exc}); "
            f"install it with {RAY_INSTALL_HINT}"
        ) from exc
    return ray


@dataclass
class RayConnection:
    """A Ray instance this process uses; ``started`` if it was started here (then shut down)."""

    ray: Any
    started: bool

    def cpus(self) -> int:
        """CPUs in the cluster (at least 1)."""
        return max(int(self.ray.cluster_resources().get("CPU", 1)), 1)

    def close(self) -> None:
        """Shut Ray down if this process started it; leave a caller's instance running."""
        if self.started:
            self.ray.shutdown()


def connect_ray(address: str | None, num_cpus: int | None = None) -> RayConnection:
    """Join the cluster at ``address`` (``auto`` or ``HOST:PORT``), or start a local instance.

    If this process already called ``ray.init`` (a test, a notebook), that instance is
    used as it is. A local instance gets ``num_cpus`` CPUs (default: all cores) and no
    dashboard. Failing to reach a cluster is a BackendError naming the address.
    """
    ray = import_ray(local=not address)
    if ray.is_initialized():
        return RayConnection(ray, started=False)
    quiet = {"logging_level": logging.WARNING, "log_to_driver": True}
    try:
        if address:
            ray.init(address=address, **quiet)
        else:
            ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, **quiet)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"--ray-address {address!r}" if address else "a local Ray instance"
        raise BackendError(f"cannot start Ray on {where}: {' '.join(str(exc).split())}") from exc
    return RayConnection(ray, started=True)


def _chunks(items: Sequence[WorkItem], size: int) -> Iterator[list[WorkItem]]:
    for i in range(0, len(items), size):
        yield list(items[i : i + size])


def chunk_size(n_items: int, workers: int) -> int:
    """Episodes per Ray call: up to 8, but at least 8 calls per worker to balance the load."""
    return max(1, min(8, n_items // (8 * workers)))


def run_ray(
    todo: Sequence[WorkItem],
    operators: Sequence[OperatorSpec],
    env_kwargs: Sequence[dict[str, Any]],
    workers: int,
    on_result: OnResult,
    connection: RayConnection,
) -> RunStats:
    """Run ``todo`` on ``workers`` Ray actors, two chunks in flight per actor.

    The actors are killed at the end, or when anything (Ctrl-C included) stops the run,
    so a long-lived cluster gets its CPUs back.
    """
    ray = connection.ray
    stats = RunStats("ray", workers)
    if not todo:
        return stats
    # No runtime_env: Ray sets OMP_NUM_THREADS to the actor's one CPU and can hand it a
    # worker it started in advance; the actor pins BLAS and torch itself (pin_threads).
    actor_cls = ray.remote(num_cpus=1)(EpisodeWorker)
    asked = time.time()
    actors = [
        actor_cls.remote(list(operators), list(env_kwargs), os.getcwd()) for _ in range(workers)
    ]
    try:
        ready = ray.get([a.warm_up.remote(todo[0]) for a in actors])
        stats.startup_s = [t - asked for _, t in ready]
        queue = list(reversed(list(_chunks(todo, chunk_size(len(todo), workers)))))
        owner: dict[Any, Any] = {}
        for actor in actors:
            for _ in range(2):
                if queue:
                    owner[actor.run_many.remote(queue.pop())] = actor
        while owner:
            done, _ = ray.wait(list(owner), num_returns=1)
            for ref in done:
                actor = owner.pop(ref)
                if queue:
                    owner[actor.run_many.remote(queue.pop())] = actor
                for result in ray.get(ref):
                    on_result(result)
                    stats.episodes += 1
    finally:
        for actor in actors:
            ray.kill(actor)
    return stats
