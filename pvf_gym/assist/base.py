"""What every assistance method shares: the codes of the built-ins and a user method's shape.

A method maps, at every control tick, the wrist state and each guide's GMR mean, covariance
and phase (and its own state) to two arrays of the N guides:

* ``q``, the intent estimate, which sums to 1 (``info["guide_probabilities"]``);
* ``w``, the weights it asks for on each guide's spring-damper, each >= 0, which need not sum
  to 1 (``info["guide_weights"]``, after the energy tank has paid for their change).

The built-in methods are compiled: each has an integer code, a packed float parameter array
and a float state array, and :func:`pvf_gym.assist.compiled.weigh` runs it inside the
physics loop with no Python per tick. A user's method is a Python object of the shape of
:class:`PythonMethod`; the env then runs its Python loop.

This package sits below :mod:`pvf_gym.control` (the controller calls it) and imports neither
MuJoCo, Gymnasium nor the controller: arrays in, arrays out.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

PAPER, HARD, ESCAPE, BLEND, CONFIDENCE, LEARNED = 0, 1, 2, 3, 4, 5
"""Codes of the built-in methods (``ControllerState.mode[M_METHOD]``)."""
EXTERNAL = 99
"""Code of a Python method: it wrote q into ``state[:N]`` and w into ``state[N:2N]``."""
PLUGIN = 98
"""Code of a compiled plug-in (:mod:`pvf_gym.assist.plugins`), called through its address."""
PLUGIN_ADDRESS = 0
"""Where a plug-in's packed parameters hold the address of its ``step`` (its own follow)."""
PLUGIN_PARAMS = 1
"""Where a plug-in's own packed parameters start."""


class MethodInputs(NamedTuple):
    """What a method sees at one control tick (read-only views; copy what you keep).

    ``x_r`` (3,) wrist position and ``xd_r`` (3,) its velocity, m and m/s; per guide, at the
    carts' phases ``phases`` (N,): ``means`` (N, 3) the GMR means, ``jac_vm`` (N, 3) the rail
    tangents dx/ds, ``cov`` (N, 3, 3) the covariances; ``maha_sq`` (N,) the squared
    Mahalanobis distance of eq. (22); ``dt`` the control period, s; ``fresh`` whether this is
    the first tick after a reset (no earlier state to continue from).
    """

    x_r: FloatArray
    xd_r: FloatArray
    means: FloatArray
    jac_vm: FloatArray
    cov: FloatArray
    phases: FloatArray
    maha_sq: FloatArray
    dt: float
    fresh: bool


@runtime_checkable
class PythonMethod(Protocol):
    """A user's assistance method, built by ``MODULE:FACTORY(**assistance_params)``.

    ``reset(n_guides)`` starts an episode; ``__call__(inputs)`` returns (q, w) for one tick:
    q (N,) >= 0 summing to 1, w (N,) >= 0. ``copy.deepcopy`` of the env deep-copies it, so
    keep its state in plain attributes.
    """

    def reset(self, n_guides: int) -> None: ...

    def __call__(self, inputs: MethodInputs) -> tuple[ArrayLike, ArrayLike]: ...


def check_outputs(name: str, q: ArrayLike, w: ArrayLike, n: int) -> tuple[FloatArray, FloatArray]:
    """q and w as float arrays of shape (n,), or a ValueError naming the method and the fault.

    A user's method runs at every tick, so a wrong output is caught where it is made rather
    than as a strange force many steps later.
    """
    qa = np.asarray(q, dtype=np.float64)
    wa = np.asarray(w, dtype=np.float64)
    for label, a in (("q", qa), ("w", wa)):
        if a.shape != (n,) or not np.isfinite(a).all() or (a < 0.0).any():
            raise ValueError(
                f"assistance method {name!r} returned {label}={a.tolist()!r}; "
                f"expected {n} finite numbers >= 0"
            )
    if abs(float(qa.sum()) - 1.0) > 1e-9:
        raise ValueError(
            f"assistance method {name!r} returned q summing to {float(qa.sum())!r}; q must sum to 1"
        )
    return qa, wa
