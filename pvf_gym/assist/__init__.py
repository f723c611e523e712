"""Assistance methods as plug-ins: how the guides' weights follow the operator's intent.

Built-in methods, one module each, compiled into the physics loop:

* :mod:`~pvf_gym.assist.paper`: eq. (21)-(22) of Raiola et al. (ISIC 2015), the default;
* :mod:`~pvf_gym.assist.hard`: all weight on the most probable guide, with hysteresis;
* :mod:`~pvf_gym.assist.escape`: the authors' later public code, SOFT mode, with an escape
  factor and the other guides' force along the active guide's tangent removed;
* :mod:`~pvf_gym.assist.blend`: policy blending with goal inference (Dragan & Srinivasa
  2013; Javdani et al. 2015);
* :mod:`~pvf_gym.assist.confidence`: the paper's p with the stiffness scaled by the
  recognition confidence 1 − H(p)/log N;
* :mod:`~pvf_gym.assist.learned`: a policy trained with stable-baselines3 against people
  sets the arbitration at the operator rate (``pvf train-method``).

:func:`resolve` turns the env's ``assistance_method`` (a registered name or
``MODULE:FACTORY``) and ``assistance_params`` into an :class:`AssistanceChoice`;
:func:`available` lists the registered names, the one list the CLI's choices and help, the
docs and the scripts are made from; :func:`register` adds a Python method by name.

Adding a method touches its module and one registry entry: a built-in's line in
``_BUILTIN`` (with its code and its branch in :mod:`~pvf_gym.assist.compiled`, the hot
path's dispatch), or, for a compiled method outside the package, the entry point of its
distribution (:mod:`~pvf_gym.assist.plugins`), which the physics loop calls by address.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from pvf_gym.assist import blend, confidence, escape, hard, learned, paper, plugins
from pvf_gym.assist.base import (
    BLEND,
    CONFIDENCE,
    ESCAPE,
    EXTERNAL,
    HARD,
    LEARNED,
    PAPER,
    PLUGIN,
    FloatArray,
    MethodInputs,
    PythonMethod,
    check_outputs,
)

_BUILTIN: dict[str, tuple[int, ModuleType]] = {
    "paper": (PAPER, paper),
    "hard": (HARD, hard),
    "escape": (ESCAPE, escape),
    "blend": (BLEND, blend),
    "confidence": (CONFIDENCE, confidence),
    "learned": (LEARNED, learned),
}
_USER: dict[str, Callable[..., PythonMethod]] = {}

DEFAULT_METHOD = "paper"
"""The env's ``assistance_method`` default: eq. (21)-(22) of the paper."""


def _compiled(name: str) -> tuple[int, Any] | None:
    """(code, module) of a compiled method, built-in or plug-in; None for any other name."""
    if name in _BUILTIN:
        return _BUILTIN[name]
    if name in plugins.names():
        return PLUGIN, plugins.load(name).module
    return None


@dataclass(frozen=True)
class AssistanceChoice:
    """A resolved method: its name, code and parameters, and for a Python method the object.

    ``params`` holds every parameter (the defaults merged with the user's) for a built-in,
    the keyword arguments given to the factory for a Python method.
    """

    name: str
    code: int
    params: dict[str, Any] = field(default_factory=dict)
    python: PythonMethod | None = None

    @property
    def compiled(self) -> bool:
        """Whether the method runs inside the compiled physics loop."""
        return self.python is None

    def pack(
        self, lengths: FloatArray, ends: FloatArray | None = None, wrist_damping: float = 1.0,
        operator_ticks: int = 1,
    ) -> FloatArray:  # fmt: skip
        """The float parameter array the compiled tick reads; ``lengths`` (N,) the guides' m.

        ``ends`` (N, 3), the guides' end points (zeros if not given), and ``wrist_damping``,
        the controller's b_w in N·s/m, are for ``blend``'s goal inference alone
        (:func:`pvf_gym.assist.blend.pack`); ``operator_ticks``, the control ticks per
        operator step (the env's ``frame_skip``), for ``learned``'s operator rate alone
        (:func:`pvf_gym.assist.learned.pack`); every other method packs from ``lengths``.
        """
        if self.python is not None:
            return np.zeros(0)
        code, module = _compiled(self.name) or (None, None)
        if code == BLEND:
            goals = np.zeros((len(lengths), 3)) if ends is None else ends
            packed = blend.pack(self.params, lengths, goals, wrist_damping)
        elif code == LEARNED:
            packed = learned.pack(self.params, lengths, operator_ticks)
        else:
            packed = np.asarray(module.pack(self.params, lengths), dtype=float)
        if code == PLUGIN:
            packed = np.concatenate([[float(plugins.load(self.name).address)], packed])
        return np.ascontiguousarray(packed)

    def state_size(self, n_guides: int) -> int:
        """Length of the method's state array (a Python method's q and w buffer: 2N)."""
        if self.python is not None:
            return 2 * n_guides
        return int((_compiled(self.name) or (0, None))[1].state_size(n_guides))


def builtins() -> tuple[str, ...]:
    """Names of the built-in methods, compiled into the physics loop, in registry order."""
    return tuple(_BUILTIN)


def available() -> tuple[str, ...]:
    """Names ``assistance_method`` accepts besides ``MODULE:FACTORY``.

    The built-ins, then the installed compiled plug-ins, then Python methods registered in
    this process.
    """
    return (*_BUILTIN, *plugins.names(), *_USER)


def defaults(name: str) -> dict[str, float | str]:
    """The default parameters of a compiled method, built-in or plug-in (a copy)."""
    found = _compiled(name)
    if found is None:
        valid = ", ".join((*_BUILTIN, *plugins.names()))
        raise ValueError(f"unknown compiled assistance method {name!r}; valid: {valid}")
    return dict(found[1].DEFAULTS)


def register(name: str, factory: Callable[..., PythonMethod]) -> None:
    """Make a Python method available by ``name`` (in this process; workers must register too)."""
    if name in _BUILTIN or name in plugins.names() or ":" in name or not name:
        raise ValueError(f"cannot register an assistance method as {name!r}")
    _USER[name] = factory


def resolve(method: str = "paper", params: Mapping[str, Any] | None = None) -> AssistanceChoice:
    """The :class:`AssistanceChoice` for ``assistance_method`` and ``assistance_params``.

    Raises ValueError, on one line: an unknown method (listing the valid ones), an unknown
    or bad parameter of a built-in (listing the valid keys), or a ``MODULE:FACTORY`` that
    cannot be imported, raises, or builds no method (naming it).
    """
    if not isinstance(method, str):
        raise ValueError(f"assistance_method must be a name or 'MODULE:FACTORY', got {method!r}")
    if params is not None and not isinstance(params, Mapping):
        raise ValueError(f"assistance_params must be a dict or None, got {params!r}")
    given = dict(params or {})
    found = _compiled(method)
    if found is not None:
        code, module = found
        unknown = sorted(set(given) - set(module.DEFAULTS))
        if unknown:
            valid = ", ".join(module.DEFAULTS) or "none"
            raise ValueError(
                f"unknown assistance_params {unknown} for method {method!r}; valid: {valid}"
            )
        merged = {**module.DEFAULTS, **given}
        try:
            module.check(merged)
        except (TypeError, ValueError) as err:
            raise ValueError(f"assistance_params of method {method!r}: {_one_line(err)}") from err
        return AssistanceChoice(method, code, merged)
    if method in _USER:
        return AssistanceChoice(method, EXTERNAL, given, _build(method, _USER[method], given))
    if ":" in method:
        module_name, _, attr = method.partition(":")
        try:
            factory = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as err:
            raise ValueError(
                f"assistance_method {method!r}: cannot import it ({_one_line(err)})"
            ) from err
        return AssistanceChoice(method, EXTERNAL, given, _build(method, factory, given))
    raise ValueError(
        f"unknown assistance_method {method!r}; valid: {', '.join(available())} or 'MODULE:FACTORY'"
    )


def _build(name: str, factory: Callable[..., Any], kwargs: dict[str, Any]) -> PythonMethod:
    """Call a user's factory; any failure is one ValueError line naming it."""
    try:
        obj = factory(**kwargs)
    except Exception as err:  # a user's code may raise anything: report it, name the method
        raise ValueError(
            f"assistance_method {name!r} failed: {type(err).__name__}: {_one_line(err)}"
        ) from err
    if not isinstance(obj, PythonMethod):
        raise ValueError(
            f"assistance_method {name!r} built {type(obj).__name__}, which has no "
            "reset(n_guides) and __call__(inputs) -> (q, w)"
        )
    return obj


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


__all__ = [
    "DEFAULT_METHOD",
    "AssistanceChoice",
    "MethodInputs",
    "PythonMethod",
    "available",
    "builtins",
    "check_outputs",
    "defaults",
    "register",
    "resolve",
]
