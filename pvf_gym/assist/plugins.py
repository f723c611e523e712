"""Compiled assistance methods from outside the package: plug-ins found by entry point.

A plug-in is a module, named in the ``pvf_gym.assist`` entry-point group of its
distribution (``[project.entry-points."pvf_gym.assist"] my_method = "my_package.my_method"``),
with what a built-in method has:

* ``DEFAULTS`` (dict), ``check(params)``, ``pack(params, lengths) -> float array`` and
  ``state_size(n)``, as in :mod:`pvf_gym.assist.hard`;
* ``step``: a ``numba.cfunc`` of :data:`SIGNATURE`,
  ``void step(params, state, maha, eps_sq, phases, xd, q, w, n, fresh, dt)``: the packed
  parameters, the method's state, the (N,) squared Mahalanobis distances of eq. (22), squared
  distances to the carts and phases, the wrist velocity (3,), and the (N,) outputs q (summing
  to 1) and w (>= 0), then N, 1 on the first tick after a reset else 0, and the tick in s.
  Every array argument is a ``CPointer(float64)`` (read them with ``numba.carray``);
* ``reference(params, state, fresh, dt, maha, eps_sq, phases, xd) -> (q, w)``: the same in
  numpy, advancing ``state`` in place, which ``tests`` hold equal to ``step``.

The physics loop calls ``step`` through its address (:func:`pvf_gym.jit.void_caller`), the
way it calls MuJoCo, so the loop stays one cached compiled function whatever plug-ins are
installed and a plug-in runs with no Python per tick. The address travels at the head of
the packed parameters (:data:`~pvf_gym.assist.base.PLUGIN_ADDRESS`); code
:data:`~pvf_gym.assist.base.PLUGIN` selects it. Worker processes find the same plug-ins,
since entry points are read from the installed distributions, not from the process.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from dataclasses import dataclass
from functools import cache
from types import ModuleType
from typing import Any

from numba import types

ENTRY_POINT_GROUP = "pvf_gym.assist"
"""The entry-point group a distribution names its compiled assistance methods in."""

_F64P = types.CPointer(types.float64)
SIGNATURE = types.void(_F64P, _F64P, _F64P, _F64P, _F64P, _F64P, _F64P, _F64P,
                       types.int32, types.int32, types.float64)  # fmt: skip
"""The C signature of a plug-in's ``step`` (see the module docstring)."""

_REQUIRED = ("DEFAULTS", "check", "pack", "state_size", "step", "reference")


@dataclass(frozen=True)
class Plugin:
    """A loaded plug-in: its name, its module and the address of its compiled ``step``."""

    name: str
    module: ModuleType
    address: int


def names() -> tuple[str, ...]:
    """The plug-ins' names, from the installed distributions' entry points, sorted."""
    return tuple(sorted({ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}))


def load(name: str) -> Plugin:
    """The plug-in ``name``, imported and checked; ValueError naming what it lacks."""
    found = [ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
             if ep.name == name]  # fmt: skip
    if not found:
        raise ValueError(f"no assistance plug-in {name!r}; installed: {', '.join(names()) or 'none'}")
    return _load(found[0].value, name)


@cache
def _load(target: str, name: str) -> Plugin:
    try:
        module: Any = importlib.import_module(target.partition(":")[0])
    except ImportError as err:
        raise ValueError(f"assistance plug-in {name!r}: cannot import {target!r} ({err})") from err
    missing = [attr for attr in _REQUIRED if not hasattr(module, attr)]
    if missing:
        raise ValueError(f"assistance plug-in {name!r} ({target}) lacks {', '.join(missing)}")
    step = module.step
    if getattr(step, "_sig", None) != SIGNATURE:
        raise ValueError(
            f"assistance plug-in {name!r}: step must be a numba.cfunc of "
            f"pvf_gym.assist.plugins.SIGNATURE ({SIGNATURE})"
        )
    plugin = Plugin(name, module, int(step.address))
    _BY_ADDRESS[plugin.address] = plugin
    return plugin


_BY_ADDRESS: dict[int, Plugin] = {}


def by_address(address: int) -> Plugin:
    """The loaded plug-in whose ``step`` is at ``address`` (for the numpy reference)."""
    return _BY_ADDRESS[address]
