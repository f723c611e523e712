"""The operator interface of the benchmark, and the check run before any worker starts.

An operator is anything with ``reset(seed)`` and ``__call__(obs, info) -> action``: the
scripted humans, the trained policies, or a user's own class. The benchmark never holds a
live operator across processes: it is named by an :class:`~.design.OperatorSpec`
(``module:factory`` plus keyword arguments) that each worker builds itself.

:func:`check_operator` builds each operator once in the main process and drives it for
one step of a reset env, so a factory that raises, an object without ``reset``, or an
action of the wrong shape is one line on the command line, not a traceback from every
worker after the pool has started.

**The env's settings** (optional): an operator that needs the env it drives (its
``max_force`` to turn newtons into actions, its ``dt``, its tasks and goals, its scene) has a
method ``bind(facts)``, which receives them as one value, an :class:`EnvFacts`.
:func:`bind_operator` calls it once after the operator is built and before its first
``reset``: in every benchmark worker (once per env-kwargs set), in :func:`check_operator`,
and in the trainers' evaluation. An operator without ``bind`` works as before.
:class:`BoundOperator` is the base class that supplies ``bind`` (it also takes an env and
reads its facts); a subclass says what it takes from them in :meth:`BoundOperator.on_bind`.
The built-in operators all are such, so ``--env-kwarg max_force=20`` does not change the
force in newtons any of them applies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray


@runtime_checkable
class Operator(Protocol):
    """What the benchmark needs of an operator (scripted, trained or your own).

    ``reset`` is called after every ``env.reset`` with the episode's seed, which the three
    modes of one episode share, so a random operator is the same person in each mode.
    ``__call__`` gets the observation and the ``info`` dict the env returned with it and
    gives the action: the operator's force in units of the env's ``max_force``, shape (3,).
    """

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode; seeds the operator's own randomness."""
        ...

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The action for ``obs``; ``info`` is what the env returned with ``obs``."""
        ...


@dataclass(frozen=True)
class EnvFacts:
    """What an operator may learn of the env it drives, as one value.

    ``max_force`` the force at action 1 (N), ``dt`` the operator's step (s), ``tasks`` the
    task names in the env's order, ``goals`` each task's goal (wrist position at placement,
    m), and ``scene`` the env's :class:`~pvf_gym.scene.CupboardScene`, for its geometry (a
    person draws their map of the furniture from it): settings and geometry only, never an
    episode's state.
    """

    max_force: float
    dt: float
    tasks: tuple[str, ...]
    goals: Mapping[str, NDArray[np.float64]]
    scene: Any

    @classmethod
    def of(cls, env: Any) -> EnvFacts:
        """The facts of ``env`` (wrapped or not: read through ``env.unwrapped``)."""
        base = env.unwrapped
        tasks = tuple(base.tasks)
        return cls(
            max_force=float(base.max_force),
            dt=float(base.dt),
            tasks=tasks,
            goals={t: np.asarray(base.task_goal(t), dtype=np.float64) for t in tasks},
            scene=base.scene,
        )


class BoundOperator:
    """Base class of operators that learn the env from its :class:`EnvFacts`.

    It supplies ``bind``; a subclass overrides :meth:`on_bind` to take what it needs.
    ``facts`` is None until the first ``bind``.
    """

    facts: EnvFacts | None = None

    def bind(self, env: EnvFacts | Any) -> None:
        """Learn the env: ``env`` is its :class:`EnvFacts`, or an env to read them from."""
        facts = env if isinstance(env, EnvFacts) else EnvFacts.of(env)
        self.facts = facts
        self.on_bind(facts)

    def on_bind(self, facts: EnvFacts) -> None:
        """Take what this operator needs from ``facts`` (here: nothing besides ``facts``)."""


def bind_operator(operator: Any, env: Any) -> None:
    """Call ``operator.bind(EnvFacts.of(env))`` if the operator has one (module docstring).

    ``env`` is an env with the settings and scene of the env the operator will drive
    (wrapped or not). It need not be the very copy: a benchmark worker binds each operator
    once, to one copy of a vector env, so the facts hold no episode state.
    """
    bind = getattr(operator, "bind", None)
    if callable(bind):
        bind(EnvFacts.of(env))


@runtime_checkable
class BatchOperator(Protocol):
    """An operator that acts for many copies of the env at once (``pvf benchmark --batch``).

    ``act_batch(obs, infos)`` replaces n calls of ``__call__``: ``obs`` is (n, obs_dim),
    one row per copy, and ``infos`` the info of Gymnasium's vector envs (each key of the
    single env's ``info`` as an array over the n copies, e.g. ``infos["task"][k]``). It
    returns the n actions, (n, 3). Row k is the same copy on every call of a batch; the rows
    of copies whose episode is over still come (their actions are not used).

    One operator drives all n copies, so what it keeps per episode it keeps per row. New
    episodes are announced by ``reset_batch(seeds, mask)``: row k starts a new episode with
    ``seeds[k]`` where ``mask[k]`` (the shape of the vector env's ``reset_mask``). A
    ``reset_batch`` whose mask holds every row starts a new batch, whose n may differ from
    the last one's (one operator serves batches of several sizes); an operator
    without ``reset_batch`` has its ``reset(seed)`` called for each new episode instead,
    which is right only for an operator without per-episode state. An operator whose
    person can change their mind reports it per row through ``intents`` (a sequence of n
    task names, None for a row that means its episode's task), as ``intent`` does for one.

    For the benchmark's files to be the same bytes at any batch size, row k's action must
    not depend on the other rows: elementwise numpy is (norms written out, not reduced by a
    BLAS call), batched torch inference is not unless its shape is fixed.
    """

    def act_batch(self, obs: NDArray[np.float32], infos: dict[str, Any]) -> NDArray[np.float32]:
        """The (n, 3) actions for the (n, obs_dim) observations of n copies."""
        ...


def has_batch(operator: Any) -> bool:
    """Whether ``operator`` acts on batches (has a callable ``act_batch``)."""
    return callable(getattr(operator, "act_batch", None))


def reset_rows(operator: Any, seeds: Sequence[int | None], mask: NDArray[np.bool_]) -> None:
    """Start new episodes in the rows of ``mask`` of a batch operator (see :class:`BatchOperator`).

    ``reset_batch(seeds, mask)`` if the operator has it, else ``reset(seed)`` once per row.
    """
    reset_batch = getattr(operator, "reset_batch", None)
    if callable(reset_batch):
        reset_batch(list(seeds), mask)
        return
    for k in np.flatnonzero(mask):
        operator.reset(seed=seeds[int(k)])


def batch_intents(operator: Any, n: int) -> list[str | None]:
    """The n rows' ``intents`` of a batch operator, None for each row if it reports none."""
    intents = getattr(operator, "intents", None)
    if intents is None:
        return [None] * n
    rows = list(intents)
    if len(rows) != n:
        raise ValueError(f"intents has {len(rows)} entries for a batch of {n} copies")
    return rows


def stack_infos(infos: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Single-env info dicts as one vector-env info (each key an array over them).

    What :meth:`BatchOperator.act_batch` takes, built from copies stepped one by one (the
    operator check, and tests).
    """
    out: dict[str, Any] = {}
    for key in infos[0]:
        values = [info[key] for info in infos]
        if isinstance(values[0], np.ndarray):
            out[key] = np.stack(values)
        elif isinstance(values[0], str) or values[0] is None:
            out[key] = np.array(values, dtype=object)
        else:
            out[key] = np.array(values)
    return out


class OperatorError(ValueError):
    """An operator that cannot be built or does not meet :class:`Operator`: one line."""


def _one_line(exc: BaseException) -> str:
    """``TypeError: message`` on one line, so a multi-line message stays one line."""
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def check_operator(name: str, build: Any, env: Any | None = None, task: str | None = None) -> Any:
    """Build an operator with ``build()``, check it and return it; an :class:`OperatorError` if not.

    Checks, in order: the factory returns without raising; the result has a callable
    ``reset`` and is callable itself; and, with ``env``, that ``bind(env)`` (if it has
    one), ``reset(seed=0)`` and one call on a reset observation work and return a finite
    action of the env's shape. Every message starts with the operator's name, so a list of
    several says which.
    """
    try:
        operator = build()
    except Exception as exc:  # noqa: BLE001 - any error of user code is reported, not raised
        raise OperatorError(f"operator {name!r}: its factory raised {_one_line(exc)}") from exc
    missing = []
    if not callable(getattr(operator, "reset", None)):
        missing.append("reset(seed)")
    if not callable(operator):
        missing.append("__call__(obs, info)")
    if missing:
        raise OperatorError(
            f"operator {name!r}: the factory returned a {type(operator).__name__} without "
            f"{' and '.join(missing)}; an operator needs reset(seed) and __call__(obs, info) -> action"
        )
    if env is None:
        return operator
    try:
        bind_operator(operator, env)
    except Exception as exc:  # noqa: BLE001 - as above
        raise OperatorError(f"operator {name!r}: bind(env) raised {_one_line(exc)}") from exc
    options = {"task": task} if task is not None else None
    obs, info = env.reset(seed=0, options=options)
    try:
        operator.reset(seed=0)
        action = operator(obs, info)
    except Exception as exc:  # noqa: BLE001 - as above
        raise OperatorError(
            f"operator {name!r}: the first step on a reset env raised {_one_line(exc)}"
        ) from exc
    shape = env.action_space.shape
    _check_action(name, action, shape, "its action")
    if has_batch(operator):
        _check_batch(name, operator, obs, info, shape)
    return operator


def _check_action(name: str, action: Any, shape: tuple[int, ...], what: str) -> None:
    """An OperatorError unless ``action`` is a finite array of ``shape``."""
    try:
        array = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise OperatorError(
            f"operator {name!r}: {what} {action!r} is not an array of numbers"
        ) from exc
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise OperatorError(
            f"operator {name!r}: {what} must be a finite array of shape {shape}, "
            f"got {array.tolist()!r}"
        )


BATCH_CHECK_ROWS = 2
"""Rows of the batch :func:`check_operator` gives ``act_batch``: more than one, so an
operator that returns one action for the whole batch fails."""


def _check_batch(
    name: str, operator: Any, obs: NDArray[np.float32], info: dict[str, Any], shape: tuple[int, ...]
) -> None:
    """``reset_batch`` (or ``reset``) and one ``act_batch`` on the reset copy, repeated in rows."""
    n = BATCH_CHECK_ROWS
    rows = np.repeat(np.asarray(obs)[None], n, axis=0)
    try:
        reset_rows(operator, list(range(n)), np.ones(n, np.bool_))
        actions = operator.act_batch(rows, stack_infos([info] * n))
        batch_intents(operator, n)
    except Exception as exc:  # noqa: BLE001 - any error of user code is reported, not raised
        raise OperatorError(
            f"operator {name!r}: act_batch on {n} reset copies raised {_one_line(exc)}"
        ) from exc
    _check_action(name, actions, (n, *shape), f"act_batch on {n} copies: its actions")
