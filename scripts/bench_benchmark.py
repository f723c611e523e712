"""Episodes/s of the batched benchmark per core, against the raw ``mj_step`` limit, in one run.

    .venv/bin/python scripts/bench_benchmark.py [--users 4 --episodes 16] [--batches 1,4,8,16,32]
                                                [--repeats 3]
    .venv/bin/python scripts/bench_benchmark.py --study      # + the 10,080-episode study
    .venv/bin/python scripts/bench_benchmark.py --study --episodes 100000 --repeats 1

**Per core.** Each operator set runs the same design (users × the env's tasks × 3 modes ×
episodes) in this process, one thread, through :class:`~pvf_gym.benchmark.worker.EpisodeWorker`
exactly as a benchmark worker runs its chunks: the calibrated population (people), the
shipped ``ppo`` operator, and a user's operator without ``act_batch`` (the tutorial's
``SpringHand``, one call per copy). The population runs at every ``--batches`` size, the
others at the default batch. Envs are built and code compiled on a warm-up design first.
Every set runs ``--repeats`` times, the sets taking turns, and its median rate is shown
with the range: this machine's speed drifts by a quarter over minutes, and taking turns
spreads the drift over all the sets alike.

**The limit** is raw ``mj_step`` of the same scene (``scripts/bench_env.py``'s replay of
the env's own states) divided by the physics steps of a mean episode of that design: the
episodes/s a core would reach if it did nothing but step MuJoCo. Raw ``mj_step`` is
measured before every operator run and the median taken, so the ratio is of one run.

**The study** (``--study``): the population study of the scale page, 42 users × 2 tasks ×
3 modes × 40 episodes (10,080), on ``--workers`` (2) workers at the default batch, as
``pvf benchmark`` runs it, on each of ``--backends`` (the local pool, and Ray on a local
instance with ``--workers`` CPUs and no dashboard), ``--repeats`` times: the median wall
time and episodes/s, each worker's start-up, and the largest peak RSS of a worker. With
``--study``, ``--episodes`` is the study's size instead: 42 × 2 × 3 × ⌈episodes / 252⌉
episodes (the per-core sets then run their default design).

**The 64-core projection** is made from what the run measured, not assumed: the per-core
rate r (episodes per second per worker after its start-up, Ray's), Ray's overhead per
task o (the mean round trip of an empty task on an actor, two in flight per actor as the
backend sends chunks, measured on the same instance), the number of chunks K the backend
cuts the design into for 64 workers, and the median start-up s of a worker:
T₆₄ = s + N / (64 r) + (K / 64) o.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from tqdm import tqdm

from pvf_gym.benchmark.design import OperatorSpec, make_design, population_specs
from pvf_gym.benchmark.runner import DEFAULT_BATCH, Job, check_env, run_jobs
from pvf_gym.benchmark.worker import EpisodeFailure, EpisodeWorker, batch_order

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "scripts"), str(ROOT / "docs" / "tutorials")]
from bench_env import env_and_raw_rates  # noqa: E402

MODES = ("none", "single", "multi")
RAW_ENV_STEPS = 1500
"""Env steps of each raw ``mj_step`` measurement (×frame_skip physics steps)."""
SET_EPISODES = 16
"""Episodes per cell of the per-core sets, by default."""
STUDY_USERS = 42
STUDY_EPISODES = 10_080
"""The scale page's study: 42 users × 2 tasks × 3 modes × 40 episodes."""
PROJECTED_WORKERS = 64


def run_set(specs: list[OperatorSpec], tasks: tuple[str, ...], episodes: int, batch: int,
            seed: int) -> tuple[float, float, int]:  # fmt: skip
    """(episodes/s, mean env steps per episode, episodes) of one design in this process."""
    design = make_design(specs, tasks, MODES, episodes, seed)
    worker = EpisodeWorker(specs, [{}], batch=batch)
    warm = make_design(specs, tasks, MODES, max(1, -(-batch // (len(specs) * len(tasks) * 3))),
                       seed + 1000)  # fmt: skip
    worker.run_many([(0, s) for s in warm])
    chunks = batch_order([(0, s) for s in design], [{}], batch, 1)
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    for chunk in chunks:
        for result in worker.run_many(chunk):
            if isinstance(result, EpisodeFailure):
                raise RuntimeError(result.describe())
            rows.append(result[2])
    seconds = time.perf_counter() - start
    dt = worker.vecs[next(iter(worker.vecs))].unwrapped.envs[0].dt
    mean_steps = statistics.fmean(r["time_s"] for r in rows) / dt
    for vec in worker.vecs.values():
        vec.close()
    return len(rows) / seconds, mean_steps, len(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--users", type=int, default=4)
    parser.add_argument(
        "--episodes", type=int, default=None,
        help="episodes per cell of the per-core sets (default 16); with --study, the study's "
        "size in episodes (default 10,080)",
    )
    parser.add_argument("--batches", default="1,4,8,16,32")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--study", action="store_true")
    parser.add_argument("--workers", type=int, default=2, help="workers of the study (default 2)")
    parser.add_argument(
        "--backends", default="local,ray", help="backends of the study (default local,ray)"
    )
    args = parser.parse_args()
    study_size = STUDY_EPISODES if args.episodes is None or not args.study else args.episodes
    if args.episodes is None or args.study:
        args.episodes = SET_EPISODES
    backends = [b for b in args.backends.split(",") if b]
    unknown = sorted(set(backends) - {"local", "ray"})
    if unknown or not backends:
        parser.error(f"--backends {args.backends!r}: valid backends are local and ray")
    if args.workers < 1 or study_size < 1:
        parser.error(f"--workers {args.workers} and --episodes {study_size} must be >= 1")
    tasks = check_env({}, "none")
    from pvf_gym.envs.cupboard import CupboardEnv

    frame_skip = CupboardEnv().frame_skip
    sets: list[tuple[str, list[OperatorSpec], int]] = [
        (f"population b={b}", population_specs(args.users, 0), int(b))
        for b in args.batches.split(",")
    ]
    sets += [
        ("ppo", [OperatorSpec("ppo", "agents.trained:load", {"name": "ppo"})], DEFAULT_BATCH),
        ("user, no act_batch", [OperatorSpec("spring", "my_operator:make")], DEFAULT_BATCH),
    ]
    print(f"{os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}; default batch {DEFAULT_BATCH}; "
          f"{args.users} users x {len(tasks)} tasks x 3 modes x {args.episodes} episodes "
          f"(ppo, user: 1 'user' x the same)")  # fmt: skip
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats} must be >= 1")
    raw_rates: list[float] = []
    rates: dict[str, list[float]] = {name: [] for name, _, _ in sets}
    shape: dict[str, tuple[int, float, int]] = {}
    runs = [(r, s) for r in range(args.repeats) for s in sets]
    for _, (name, specs, batch) in tqdm(runs, desc="operator sets x repeats", leave=False):
        raw_rates.append(env_and_raw_rates(RAW_ENV_STEPS, seed=len(raw_rates))[1])
        episodes = args.episodes * (args.users if len(specs) == 1 else 1)
        rate, steps, n = run_set(specs, tasks, episodes, batch, seed=0)
        rates[name].append(rate)
        shape[name] = (batch, steps, n)
    raw = statistics.median(raw_rates)
    print(
        f"raw mj_step/s of the scene: median {raw:,.0f} of {len(raw_rates)} "
        f"(min {min(raw_rates):,.0f}, max {max(raw_rates):,.0f}); frame_skip {frame_skip}"
    )
    print(f"episodes/s: median of {args.repeats} runs (min-max); limit and ratio from the medians")
    print(f"{'operators':<22} {'batch':>5} {'episodes':>8} {'mean steps':>10} "
          f"{'episodes/s':>10} {'(min-max)':>13} {'limit':>7} {'ratio':>6}")  # fmt: skip
    for name, got in rates.items():
        batch, steps, n = shape[name]
        rate, limit = statistics.median(got), raw / (steps * frame_skip)
        spread = f"({min(got):.1f}-{max(got):.1f})"
        print(f"{name:<22} {batch:>5} {n:>8} {steps:>10.1f} {rate:>10.1f} {spread:>13} "
              f"{limit:>7.1f} {rate / limit:>6.2f}")  # fmt: skip
    print(
        f"peak RSS of this process (every set above): "
        f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
    )
    if args.study:
        for backend in backends:
            study(study_size, args.workers, backend, args.repeats)


class PeakRss:
    """The peak RSS (``VmHWM``) of this process's workers, read from ``/proc`` while they run.

    A worker is a descendant of this process: a local pool's child, or a Ray actor, a child
    of the raylet this process started, whose process title names the actor class
    (``ray::EpisodeWorker...``); Ray's own servers are not counted. Not
    ``getrusage(RUSAGE_CHILDREN)``: a spawned worker is forked before it executes a fresh
    interpreter, and that maximum counts the parent's memory the fork briefly maps.
    """

    def __init__(self, ray_actors: bool, period: float = 0.5) -> None:
        self.peak_kb: dict[int, int] = {}
        self._ray = ray_actors
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, args=(period,), daemon=True)

    def __enter__(self) -> PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _watch(self, period: float) -> None:
        me = os.getpid()
        while not self._stop.wait(period):
            status: dict[int, dict[str, str]] = {}
            for path in Path("/proc").glob("[0-9]*/status"):
                try:
                    status[int(path.parent.name)] = dict(
                        line.split(":", 1) for line in path.read_text().splitlines()
                    )
                except (OSError, ValueError):
                    continue
            parent = {pid: int(f.get("PPid", "0").strip() or 0) for pid, f in status.items()}
            for pid, fields in status.items():
                if "VmHWM" not in fields or not self._is_worker(pid, parent, me):
                    continue
                kb = int(fields["VmHWM"].split()[0])
                self.peak_kb[pid] = max(kb, self.peak_kb.get(pid, 0))

    def _is_worker(self, pid: int, parent: dict[int, int], me: int) -> bool:
        if not self._ray:
            return parent.get(pid) == me
        up, seen = parent.get(pid, 0), 0
        while up not in (0, 1, me) and seen < 16:
            up, seen = parent.get(up, 0), seen + 1
        if up != me:
            return False
        try:
            title = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0]
        except OSError:
            return False
        return title.startswith(b"ray::EpisodeWorker") or pid in self.peak_kb

    def largest_mb(self) -> float:
        """The largest worker's peak, MB (local: the pool's workers and its resource tracker)."""
        return max(self.peak_kb.values(), default=0) / 1024


def ray_task_overhead_s(workers: int, tasks: int = 400) -> float:
    """Seconds per empty task on ``workers`` Ray actors, two in flight per actor as
    :func:`~pvf_gym.benchmark.backends.run_ray` sends chunks; on the running instance."""
    import ray

    @ray.remote(num_cpus=1)
    class Echo:
        def ping(self) -> int:
            return 0

    actors = [Echo.remote() for _ in range(workers)]
    ray.get([a.ping.remote() for a in actors])
    start = time.perf_counter()
    pending = {a.ping.remote(): a for a in actors for _ in range(2)}
    sent = len(pending)
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            actor = pending.pop(ref)
            if sent < tasks:
                pending[actor.ping.remote()] = actor
                sent += 1
    seconds = time.perf_counter() - start
    for a in actors:
        ray.kill(a)
    return seconds * workers / sent


def study(size: int, workers: int, backend: str, repeats: int) -> None:
    """The population study of ``size`` episodes on ``workers`` workers of ``backend``, ``repeats`` times."""
    from pvf_gym.benchmark.backends import BackendError, connect_ray

    specs = population_specs(STUDY_USERS, 0)
    tasks = check_env({}, "none")
    cells = STUDY_USERS * len(tasks) * len(MODES)
    design = make_design(specs, tasks, MODES, -(-size // cells), 0)
    walls: list[float] = []
    peaks_mb: list[float] = []
    starts: list[float] = []
    rates: list[float] = []
    overheads: list[float] = []
    connection = None
    if backend == "ray":
        try:
            connection = connect_ray(None, workers)
        except BackendError as exc:
            print(f"study on ray skipped: {exc}")
            return
    try:
        for r in range(repeats):
            with tempfile.TemporaryDirectory() as tmp, PeakRss(backend == "ray") as peaks:
                bar = tqdm(total=len(design), unit="episode", desc=f"study {backend} {r + 1}/{repeats}")
                start = time.perf_counter()
                done, stats = run_jobs([Job(Path(tmp) / "study", design)], specs, workers,
                                       bar.update, backend=backend, batch=DEFAULT_BATCH)  # fmt: skip
                wall = time.perf_counter() - start
                bar.close()
            assert done
            walls.append(wall)
            peaks_mb.append(peaks.largest_mb())
            starts += stats.startup_s
            rates.append(len(design) / (wall - statistics.median(stats.startup_s)) / workers)
            if backend == "ray":
                overheads.append(ray_task_overhead_s(workers))
    finally:
        if connection is not None:
            connection.close()
    wall = statistics.median(walls)
    print(f"study ({backend}): {len(design)} episodes on {workers} workers, batch {DEFAULT_BATCH}: "
          f"median {wall:.1f} s wall of {repeats} (min {min(walls):.1f}, max {max(walls):.1f}; "
          f"{len(design) / wall:.1f} episodes/s); worker start-up median "
          f"{statistics.median(starts):.1f} s; per worker after start-up "
          f"{statistics.median(rates):.1f} episodes/s; peak worker RSS {max(peaks_mb):.0f} MB; "
          f"load {os.getloadavg()[0]:.2f} at the end")  # fmt: skip
    if backend == "ray":
        rate, per_task, start_s = statistics.median(rates), statistics.median(overheads), statistics.median(starts)
        n = PROJECTED_WORKERS
        chunks = len(batch_order([(0, s) for s in design], [{}], DEFAULT_BATCH, n))
        projected = start_s + len(design) / (n * rate) + chunks / n * per_task
        print(f"projected on a {n}-core Ray cluster: {projected:.1f} s = start-up {start_s:.1f} s "
              f"+ {len(design)} episodes / ({n} x {rate:.1f} episodes/s) "
              f"+ {chunks} tasks / {n} x Ray's {1e3 * per_task:.2f} ms per task")  # fmt: skip


if __name__ == "__main__":
    main()
