"""The built-in methods in plain numpy, dispatched by code: the reference of :mod:`pvf_gym.assist.compiled`.

Each method's reference is assembled from the small functions of its own module, which hold
one equation each; ``tests/test_assist.py`` holds the compiled forms equal to these to
1e-12 and these to hand computations.
"""

from __future__ import annotations

import numpy as np

from pvf_gym.assist import base, blend, confidence, escape, hard, learned, paper, plugins
from pvf_gym.assist.base import FloatArray


def reference_weigh(
    code: int, params: FloatArray, state: FloatArray, fresh: bool, dt: float,
    maha: FloatArray, eps_sq: FloatArray, phases: FloatArray, xd: FloatArray,
    x_r: FloatArray | None = None, f_h: FloatArray | None = None,
    s_dot: FloatArray | None = None, jac_vm: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(q, w) of the method ``code``; advances ``state`` in place, as :func:`pvf_gym.assist.compiled.weigh`.

    ``x_r`` and ``f_h`` (3,), the wrist position and the operator's force, ``s_dot`` (N,)
    the carts' phase velocities and ``jac_vm`` (N, 3) the rails' tangents default to zeros.
    """
    x_r = np.zeros(3) if x_r is None else x_r
    f_h = np.zeros(3) if f_h is None else f_h
    s_dot = np.zeros(len(maha)) if s_dot is None else s_dot
    jac_vm = np.zeros((len(maha), 3)) if jac_vm is None else jac_vm
    if code == base.PAPER:
        return paper.reference(maha)
    if code == base.HARD:
        return hard.reference(maha, params, state, fresh, dt)
    if code == base.ESCAPE:
        return escape.reference(eps_sq, params, state, fresh, dt)
    if code == base.BLEND:
        return blend.reference(eps_sq, phases, xd, params, state, fresh, dt, x_r, f_h)
    if code == base.CONFIDENCE:
        return confidence.reference(maha, params)
    if code == base.LEARNED:
        return learned.reference(maha, eps_sq, phases, s_dot, jac_vm, xd, x_r, f_h, params, state, fresh, dt)
    if code == base.EXTERNAL:
        n = len(maha)
        return state[:n].copy(), state[n : 2 * n].copy()
    if code == base.PLUGIN:
        method = plugins.by_address(int(params[base.PLUGIN_ADDRESS])).module
        q, w = method.reference(params[base.PLUGIN_PARAMS:], state, fresh, dt, maha, eps_sq, phases, xd)
        return np.asarray(q, dtype=np.float64), np.asarray(w, dtype=np.float64)
    raise ValueError(f"unknown method code {code}")


def reference_removal(
    code: int, state: FloatArray, w: FloatArray, forces: FloatArray, jac_vm: FloatArray
) -> FloatArray:
    """The method's extra force on the wrist (3,), given the applied weights."""
    if code == base.ESCAPE:
        return escape.tangent_removal(w, forces, jac_vm, state)
    return np.zeros(3)
