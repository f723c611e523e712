"""Episodes of a benchmark design stepped n at a time through the native vector env.

One worker's episodes of one (job, env group, operator) run through a
:class:`~pvf_gym.envs.vector.CupboardVectorEnv` of n copies with autoreset disabled: every
copy starts an episode of the list, and as an episode ends its copy is refilled with the
next episode of the list, in list order, while the others go on. A copy that has ended and
has nothing left waits, held by the vector env without being stepped.

The modes of a job share one vector env (the mode is the reset option ``assistance``); so
does every env kwarg but the method and its parameters, which apply to "multi" only
(:func:`env_group`). Each copy's episode is reset with its spec's seed, task and mode, as
the single env of :func:`~pvf_gym.benchmark.episode.run_episode` is, and the vector env's
copies are bit for bit single envs; so an episode's row does not depend on the batch size,
on which copy ran it, or on what the other copies ran (``tests/test_batch.py``).

The operator acts for all its copies in one call when it has ``act_batch``
(:class:`~pvf_gym.benchmark.operator.BatchOperator`); else each copy has an operator of its
own, built from the same spec, called once per step for its copy. What the measures need
is recorded per copy into preallocated arrays, one numpy write per key and step for the
whole batch, and becomes the same :class:`~pvf_gym.benchmark.episode.EpisodeLog` that
``run_episode`` builds from the single env's info dicts.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym.benchmark.design import EpisodeSpec, make_kwargs
from pvf_gym.benchmark.episode import LOGGED, EpisodeLog, episode_log, operator_intent
from pvf_gym.benchmark.operator import batch_intents, has_batch, reset_rows
from pvf_gym.envs.vector import info_value


def env_group(env_kwargs: Mapping[str, Any], mode: str, method: str) -> str:
    """The key of the vector env an episode of (``mode``, ``method``) runs in, for one job.

    The kwargs of its single env (:func:`~pvf_gym.benchmark.design.make_kwargs`) without
    ``assistance``, which is set per copy at reset; as canonical JSON, so equal kwargs
    share one vector env.
    """
    kwargs = make_kwargs(env_kwargs, mode, method)
    kwargs.pop("assistance")
    return json.dumps(kwargs, sort_keys=True, default=repr)


def row_info(infos: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Copy i's info as the single env gives it (Python scalars, array copies)."""
    return {k: info_value(v[i]) for k, v in infos.items() if not k.startswith("_")}


class EpisodeRecorder:
    """Each copy's per-step records (row 0 after reset, row t after step t), as arrays.

    Time-major rings over the batch's steps: step g of the batch writes every copy's row
    into slot ``g % capacity`` with one slice assignment per key, whatever copies are
    running; an episode is gathered from its slots when it ends (before its copy is
    refilled, whose reset row then takes the slot). ``capacity`` is the longest episode
    plus its reset row; a longer episode is an error, not a wrap into its own rows. The
    running return is summed in the order ``run_episode`` sums it (0.0, then each step's
    reward), so the two agree to the bit (a held copy's reward is 0.0 and its sum unused).
    """

    def __init__(self, n: int, capacity: int) -> None:
        self.n = n
        self.capacity = capacity
        self.buffers: dict[str, NDArray[Any]] = {}
        self.intents: list[list[str] | None] = [None] * capacity
        self.step = 0
        self.start_step = np.zeros(n, np.int64)
        self.returns = np.zeros(n)

    def _buffer(self, key: str, value: NDArray[Any]) -> NDArray[Any]:
        buf = self.buffers.get(key)
        if buf is None:
            buf = np.zeros((self.capacity, self.n, *value.shape[1:]), dtype=value.dtype)
            self.buffers[key] = buf
        return buf

    def start(self, rows: NDArray[np.intp], infos: Mapping[str, Any], intents: list[str]) -> None:
        """Row 0 of the copies ``rows``: their reset info and their operators' intents."""
        at = self.step % self.capacity
        for key in LOGGED:
            self._buffer(key, infos[key])[at, rows] = infos[key][rows]
        slot = self.intents[at]
        self.intents[at] = slot = list(intents) if slot is None else slot
        for k in rows:
            slot[int(k)] = intents[int(k)]
        self.start_step[rows] = self.step
        self.returns[rows] = 0.0

    def add(
        self, infos: Mapping[str, Any], rewards: NDArray[np.float64], intents: list[str]
    ) -> None:
        """The next row of every copy: the step's info and rewards, and the intents that
        chose its actions (running copies' rows are kept; the others' are overwritten later)."""
        self.step += 1
        at = self.step % self.capacity
        for key in LOGGED:
            self.buffers[key][at] = infos[key]
        self.intents[at] = intents
        self.returns += rewards

    def log(self, k: int, last: Mapping[str, Any], env: Any, mode_task: str) -> EpisodeLog:
        """Copy k's finished episode as the :class:`EpisodeLog` ``run_episode`` would build.

        ``last`` is the info of the step that ended it; ``env`` one of the vector env's
        copies (for the names, ``dt``, places and the method); ``mode_task`` the episode's task.
        """
        length = self.step - int(self.start_step[k]) + 1
        if length > self.capacity:
            raise RuntimeError(
                f"an episode ran {length - 1} steps, more than the {self.capacity - 1} the "
                "benchmark records (the env's max_episode_steps)"
            )
        slots = np.arange(self.start_step[k], self.step + 1) % self.capacity
        columns = {key: self.buffers[key][slots, k] for key in LOGGED}
        intents = [self.intents[int(i)][k] for i in slots]  # type: ignore[index]
        end = {key: last[key][k] for key in ("n_collisions", "success", "physics_error")}
        return episode_log(env, mode_task, columns, end, float(self.returns[k]), intents)


@dataclass
class BatchFailure:
    """Where a batch stopped: the episode (the first running copy's), the step, who raised."""

    spec: EpisodeSpec
    step: int | None
    source: str
    exc: BaseException


Finished = Callable[[EpisodeSpec, EpisodeLog], None]
"""Called with each episode's spec and log as it ends, in the order episodes end."""


class OperatorSet:
    """The operator(s) driving the n copies of one batch.

    A batch operator (``act_batch``) drives every copy itself; any other operator is built
    once per copy (``build(k)``), so an operator with per-episode state keeps one episode
    per object, as in the single env.
    """

    def __init__(self, n: int, build: Callable[[int], Any]) -> None:
        first = build(0)
        self.batched = has_batch(first)
        self.n = n
        self.ops = [first] if self.batched else [first, *(build(k) for k in range(1, n))]
        self.steps = np.zeros(n, np.int64)
        self.acting: int | None = None
        """The copy whose operator is computing its action (None: ``act_batch``, all)."""

    def reset(self, seeds: list[int | None], mask: NDArray[np.bool_]) -> None:
        """New episodes in the rows of ``mask``, seeded with ``seeds``."""
        self.steps[mask] = 0
        if self.batched:
            reset_rows(self.ops[0], seeds, mask)
            return
        for k in np.flatnonzero(mask):
            self.ops[int(k)].reset(seed=seeds[int(k)])

    def act(
        self, obs: NDArray[np.float32], infos: Mapping[str, Any], running: NDArray[np.bool_]
    ) -> NDArray[np.float64]:
        """The (n, 3) actions; rows not ``running`` are zero (or what ``act_batch`` gave)."""
        self.steps[running] += 1
        if self.batched:
            actions = np.asarray(self.ops[0].act_batch(obs, dict(infos)), dtype=np.float64)
            if actions.shape != (self.n, 3):
                raise ValueError(
                    f"act_batch returned actions of shape {actions.shape} for {self.n} copies; "
                    f"it must return ({self.n}, 3)"
                )
            return actions
        actions = np.zeros((self.n, 3))
        for k in np.flatnonzero(running):
            self.acting = int(k)
            actions[k] = self.ops[int(k)](obs[k], row_info(infos, int(k)))
        self.acting = None
        return actions

    def intents(self, tasks: Sequence[str]) -> list[str]:
        """What each row's operator means now: its ``intent(s)``, else the row's task."""
        if self.batched:
            rows = batch_intents(self.ops[0], self.n)
            return [t if i is None else str(i) for i, t in zip(rows, tasks, strict=True)]
        return [operator_intent(op, t) for op, t in zip(self.ops, tasks, strict=True)]


def run_batch(
    vec: Any,
    specs: Sequence[EpisodeSpec],
    operators: OperatorSet,
    finished: Finished,
    capacity: int,
) -> BatchFailure | None:
    """Run ``specs`` through ``vec`` (n copies, autoreset disabled), refilling copies in order.

    ``finished`` gets each episode as it ends. On an exception of the operator or the env
    the run stops and returns a :class:`BatchFailure` (the episodes that ended before it
    were passed to ``finished``); KeyboardInterrupt propagates.
    """
    base = vec.unwrapped
    n = base.num_envs
    if len(specs) < n:
        raise ValueError(f"{len(specs)} episodes for a batch of {n} copies: build fewer copies")
    queue = deque(specs)
    slot: list[EpisodeSpec | None] = [None] * n
    recorder = EpisodeRecorder(n, capacity)
    running = np.zeros(n, np.bool_)
    first = queue[0]
    source = "env"
    try:
        obs, infos = _refill(vec, queue, slot, running, recorder, operators, fresh=True)
        tasks = [s.task for s in slot if s is not None]
        while running.any():
            source = "operator"
            actions = operators.act(obs, infos, running)
            intents = operators.intents(tasks)
            source = "env"
            obs, rewards, terminated, truncated, infos = vec.step(actions)
            recorder.add(infos, rewards, intents)
            ended = running & (terminated | truncated)
            if not ended.any():
                continue
            for k in np.flatnonzero(ended):
                spec = slot[int(k)]
                assert spec is not None
                finished(spec, recorder.log(int(k), infos, base.envs[int(k)], spec.task))
                slot[int(k)] = None
                running[k] = False
            if queue:
                obs, infos = _refill(vec, queue, slot, running, recorder, operators, obs, infos)
                tasks = [s.task if s is not None else t for s, t in zip(slot, tasks, strict=True)]
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - a user's operator may raise anything
        k = operators.acting  # a per-copy operator raised: its copy; else the first running
        if k is None:
            rows = np.flatnonzero(running)
            k = int(rows[0]) if len(rows) else 0
        spec = slot[k] or first
        return BatchFailure(spec, int(operators.steps[k]), source, exc)
    return None


def _refill(
    vec: Any,
    queue: deque[EpisodeSpec],
    slot: list[EpisodeSpec | None],
    running: NDArray[np.bool_],
    recorder: EpisodeRecorder,
    operators: OperatorSet,
    obs: NDArray[np.float32] | None = None,
    infos: dict[str, Any] | None = None,
    fresh: bool = False,
) -> tuple[NDArray[np.float32], dict[str, Any]]:
    """Start the next episodes of ``queue`` in the free copies; the batch's obs and info.

    ``fresh``: the first reset of the batch, which resets every copy (there are at least as
    many episodes as copies); else only the free copies are reset (``reset_mask``) and
    their rows of ``obs`` and ``infos`` replaced.
    """
    n = len(slot)
    mask = np.zeros(n, np.bool_)
    for k in range(n):
        if slot[k] is None and queue:
            slot[k] = queue.popleft()
            mask[k] = True
    placeholder = next(s for s in slot if s is not None)
    specs = [s if s is not None else placeholder for s in slot]
    seeds: list[int | None] = [s.seed if m else None for s, m in zip(specs, mask, strict=True)]
    options: dict[str, Any] = {"task": [s.task for s in specs],
                               "assistance": [s.mode for s in specs]}  # fmt: skip
    if not fresh:
        options["reset_mask"] = mask
    new_obs, new_infos = vec.reset(seed=seeds, options=options)
    rows = np.flatnonzero(mask)
    if fresh or obs is None or infos is None:
        infos = {k: v for k, v in new_infos.items() if not k.startswith("_")}
    else:
        for key in infos:
            if not key.startswith("_"):  # the step's masks are all True and read-only
                infos[key][rows] = new_infos[key][rows]
    running |= mask
    operators.reset(seeds, mask)
    recorder.start(rows, infos, operators.intents([s.task for s in specs]))
    return new_obs, infos
