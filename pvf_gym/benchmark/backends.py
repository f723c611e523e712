"""Where the episodes of a benchmark run: a local process pool or Ray, same rows either way.

Both backends run the same :class:`~pvf_gym.benchmark.worker.EpisodeWorker`, a long-lived object per worker process
that pins BLAS and torch to one thread, builds its vector envs and operators once, and
then steps the episodes it is sent ``batch`` at a time (:mod:`pvf_gym.benchmark.batch`).
Only the episode specs go out, in chunks of one operator's episodes of one env group
(:func:`~pvf_gym.benchmark.worker.batch_order`), and only the finished rows come back; the main process stays the
only writer of ``episodes.csv``, and its rows are the same bytes on either backend, at any
batch size, because each episode is a pure function of its spec (seeded operator, seeded
env copy, one thread).

* ``local``: a ``spawn`` :class:`~concurrent.futures.ProcessPoolExecutor` whose
  initializer builds the worker; ``2 × workers`` chunks in flight.
* ``ray``: one Ray actor per worker (``num_cpus=1``) on an existing cluster
  (``ray.init(address=...)``) or on a local Ray instance started here, two chunks in
  flight per actor. Ray is an optional dependency (``pip install -e ".[ray]"``).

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
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from pvf_gym.benchmark.design import OperatorSpec
from pvf_gym.benchmark.worker import (
    EpisodeFailure,
    EpisodeWorker,
    WorkItem,
    WorkResult,
    batch_order,
)

BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = 'pip install -e ".[ray]"'


class BackendError(ValueError):
    """A backend that cannot be used as asked (Ray missing, a bad address): a user error."""


@dataclass
class RunStats:
    """What a backend measured: each worker's start-up (s, wall clock) and the episodes run."""

    backend: str
    workers: int
    startup_s: list[float] = field(default_factory=list)
    episodes: int = 0


OnResult = Callable[[WorkResult | EpisodeFailure], None]
"""The driver's callback for each episode back from a worker: it records a row, and raises
:class:`~pvf_gym.benchmark.worker.EpisodeError` for a failure (which stops the run; the rows before it are kept)."""


# ---------------------------------------------------------------------------- local
_LOCAL: dict[str, EpisodeWorker] = {}


def _local_init(
    operators: Sequence[OperatorSpec],
    env_kwargs: Sequence[dict[str, Any]],
    search_path: str,
    env_ids: Sequence[str] | None = None,
    batch: int = 1,
) -> None:
    _LOCAL["worker"] = EpisodeWorker(operators, env_kwargs, search_path, env_ids, remote=True,
                                     batch=batch)  # fmt: skip


def _local_warm_up(item: WorkItem) -> tuple[int, float]:
    return _LOCAL["worker"].warm_up(item)


def _local_run_many(items: list[WorkItem]) -> list[WorkResult | EpisodeFailure]:
    return _LOCAL["worker"].run_many(items)


def run_local(
    todo: Sequence[WorkItem],
    operators: Sequence[OperatorSpec],
    env_kwargs: Sequence[dict[str, Any]],
    workers: int,
    on_result: OnResult,
    env_ids: Sequence[str] | None = None,
    batch: int = 1,
) -> RunStats:
    """Run ``todo`` on ``workers`` local processes (in this process when ``workers`` is 1).

    The episodes go out in chunks (:func:`~pvf_gym.benchmark.worker.batch_order`), two per worker in flight; each
    worker steps ``batch`` of them at a time.
    """
    stats = RunStats("local", workers)
    if not todo:
        return stats
    chunks = batch_order(todo, env_kwargs, batch, workers)
    if workers == 1:
        worker = EpisodeWorker(operators, env_kwargs, os.getcwd(), env_ids, batch=batch)
        asked = time.time()
        stats.startup_s.append(worker.warm_up(todo[0])[1] - asked)
        for chunk in chunks:
            for result in worker.run_many(chunk):
                on_result(result)
                stats.episodes += 1
        return stats
    context = multiprocessing.get_context("spawn")
    asked = time.time()
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_local_init,
                               initargs=(list(operators), list(env_kwargs), os.getcwd(), env_ids,
                                         batch))  # fmt: skip
    try:
        # One warm-up per worker, most likely: the pool starts a process per submit until it
        # is full, and a process that takes two reports once (keyed by pid).
        warm = [pool.submit(_local_warm_up, todo[0]) for _ in range(workers)]
        stats.startup_s = [t - asked for t in dict(f.result() for f in warm).values()]
        pending: set[Future[list[WorkResult | EpisodeFailure]]] = set()
        queue = list(reversed(chunks))
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                pending.add(pool.submit(_local_run_many, queue.pop()))
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                for result in fut.result():
                    on_result(result)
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


def run_ray(
    todo: Sequence[WorkItem],
    operators: Sequence[OperatorSpec],
    env_kwargs: Sequence[dict[str, Any]],
    workers: int,
    on_result: OnResult,
    connection: RayConnection,
    env_ids: Sequence[str] | None = None,
    batch: int = 1,
) -> RunStats:
    """Run ``todo`` on ``workers`` Ray actors, two chunks in flight per actor.

    The chunks are :func:`~pvf_gym.benchmark.worker.batch_order`'s. The actors are killed at
    the end, or when anything (Ctrl-C included) stops the run, so a long-lived cluster gets
    its CPUs back.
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
        actor_cls.remote(list(operators), list(env_kwargs), os.getcwd(), env_ids, True, batch)
        for _ in range(workers)
    ]
    try:
        ready = ray.get([a.warm_up.remote(todo[0]) for a in actors])
        stats.startup_s = [t - asked for _, t in ready]
        queue = list(reversed(batch_order(todo, env_kwargs, batch, workers)))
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
