"""The built-in methods behind one compiled entry point, chosen by code in the physics loop.

:func:`weigh` is what the controller kernel calls at every tick: one fixed signature for
every method, so the env's physics loop is one compiled function whatever the method, and
choosing a method costs an integer compare per tick. :func:`removal_into` adds the force
terms a method has besides its weights (only ``escape``'s tangent removal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pvf_gym.assist import base, blend, confidence, escape, hard, learned, paper
from pvf_gym.jit import void_caller

_call_plugin = void_caller("ppppppppiid")
"""A plug-in's ``step`` (:data:`pvf_gym.assist.plugins.SIGNATURE`) by its address."""


@njit(cache=True, error_model="numpy")
def weigh(
    code: int, params: np.ndarray, state: np.ndarray, fresh: bool, dt: float,
    maha: np.ndarray, eps_sq: np.ndarray, phases: np.ndarray, xd: np.ndarray,
    x_r: np.ndarray, f_h: np.ndarray, s_dot: np.ndarray, jac_vm: np.ndarray, q: np.ndarray,
    w: np.ndarray,
) -> None:  # fmt: skip
    """Write the intent estimate ``q`` and the weights asked for ``w`` (N,); advance ``state``.

    ``maha`` the squared Mahalanobis distances of eq. (22), ``eps_sq`` the squared distances
    to the carts, ``phases`` the carts' phases the guides were evaluated at, ``xd`` the
    wrist velocity, ``x_r`` its position, ``f_h`` the operator's force on it, ``s_dot`` the
    carts' phase velocities and ``jac_vm`` (N, 3) the rails' tangents; all (N,) but ``xd``,
    ``x_r`` and ``f_h`` (3,). A plug-in sees the tick without ``x_r``, ``f_h``, ``s_dot``
    and ``jac_vm``.
    """
    if code == base.PAPER:
        paper.step(maha, q, w)
    elif code == base.HARD:
        hard.step(params, state, fresh, dt, maha, q, w)
    elif code == base.ESCAPE:
        escape.step(params, state, fresh, dt, eps_sq, q, w)
    elif code == base.BLEND:
        blend.step(params, state, fresh, dt, eps_sq, phases, xd, x_r, f_h, q, w)
    elif code == base.CONFIDENCE:
        confidence.step(params, maha, q, w)
    elif code == base.LEARNED:
        learned.step(params, state, fresh, dt, maha, eps_sq, phases, s_dot, jac_vm, xd, x_r, f_h, q, w)
    elif code == base.EXTERNAL:
        n = q.shape[0]
        for i in range(n):
            q[i] = state[i]
            w[i] = state[n + i]
    elif code == base.PLUGIN:
        plugin_step(params, state, fresh, dt, maha, eps_sq, phases, xd, q, w)


@njit(cache=True, error_model="numpy")
def plugin_step(
    params: np.ndarray, state: np.ndarray, fresh: bool, dt: float, maha: np.ndarray,
    eps_sq: np.ndarray, phases: np.ndarray, xd: np.ndarray, q: np.ndarray, w: np.ndarray,
) -> None:  # fmt: skip
    """Call a plug-in's ``step`` on contiguous copies of the inputs (columns of the tick's
    guide outputs are strided), then copy its q and w out."""
    # buf: rows maha, eps_sq, phases, q, w of n each, then xd (3,); addresses in bytes.
    n = q.shape[0]
    buf = np.empty((5, n))
    xd_c = np.empty(3)
    for i in range(n):
        buf[0, i] = maha[i]
        buf[1, i] = eps_sq[i]
        buf[2, i] = phases[i]
    for r in range(3):
        xd_c[r] = xd[r]
    row = buf.ctypes.data
    step = buf.strides[0]
    _call_plugin(
        int(params[base.PLUGIN_ADDRESS]),
        (params.ctypes.data + params.strides[0] * base.PLUGIN_PARAMS, state.ctypes.data, row,
         row + step, row + 2 * step, xd_c.ctypes.data, row + 3 * step, row + 4 * step, n,
         1 if fresh else 0, dt),
    )  # fmt: skip
    for i in range(n):
        q[i] = buf[3, i]
        w[i] = buf[4, i]


@njit(cache=True, error_model="numpy")
def has_removal(code: int) -> bool:
    """Whether the method adds a force term besides its weights."""
    return code == base.ESCAPE


@njit(cache=True, error_model="numpy")
def removal_into(
    code: int, state: np.ndarray, w: np.ndarray, forces: np.ndarray, jac_vm: np.ndarray,
    out: np.ndarray,
) -> None:  # fmt: skip
    """The method's extra force on the wrist (3,) into ``out``, given the applied weights."""
    if code == base.ESCAPE:
        escape.removal_into(w, forces, jac_vm, state, out)
    else:
        for r in range(3):
            out[r] = 0.0
