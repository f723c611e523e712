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
method ``bind(env)``. :func:`bind_operator` calls it once after the operator is built and
before its first ``reset``: in every benchmark worker (once per env-kwargs set), in
:func:`check_operator`, and in the trainers' evaluation. An operator without ``bind`` works
as before. The built-in operators all have one, so ``--env-kwarg max_force=20`` does not
change the force in newtons any of them applies.
"""

from __future__ import annotations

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


def bind_operator(operator: Any, env: Any) -> None:
    """Call ``operator.bind(env)`` if the operator has one (see the module docstring).

    ``env`` is the env the operator will drive (wrapped or not; read ``env.unwrapped``).
    """
    bind = getattr(operator, "bind", None)
    if callable(bind):
        bind(env)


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
    try:
        array = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise OperatorError(
            f"operator {name!r}: its action {action!r} is not an array of numbers"
        ) from exc
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise OperatorError(
            f"operator {name!r}: its action must be a finite array of shape {shape}, "
            f"got {array.tolist()!r}"
        )
    return operator
