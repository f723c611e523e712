"""``escape``: the SOFT mode of the paper's authors' later public code, in two parts.

After graiola/virtual-fixtures, ``mechanism_manager/src/mechanism_manager.cpp`` (LGPL; read,
not copied), added there "to avoid being locked if one or more guides overlap":

1. **An absolute activation** per guide that falls with the distance to it, set by an
   escape factor a (1/m):

       s_i = exp(−a d_i),   d_i = ‖x_vm,i − x_r‖,
       q_i = s_i / Σ_j s_j  (their HARD weights, here the intent estimate),
       w_i = s_i · q_i = s_i² / Σ_j s_j  (their SOFT weights, applied).

   Near one guide w ≈ s ≤ 1, and every weight fades when the wrist leaves every guide, so
   the person can always pull free, unlike eq. (21) whose weights sum to one. On one guide
   w = s, and its spring's pull k d e^(−a d) peaks at d = 1/a with the breakaway force
   k / (a e): 12.9 N at 5 cm for the default a = 20 /m and the paper's k = 700 N/m, so a
   person pushing 20 N leaves a guide they do not want. (FACTS read exp(−150 d) in their
   code, unverified; at k = 700 N/m that caps every guide's pull at 1.7 N, no guidance.) q is computed
   as a softmax of −a d (the ratio is unchanged), so guides far away give 0, not 0/0.

2. **Tangent removal.** The active guide is the one of largest q. For each guide i, the
   component of its force along every other guide j's unit tangent t_j = J_vm,j/‖J_vm,j‖ is
   removed, weighted by a fade factor f_j:

       F_rem = −Σ_i w_i Σ_{j≠i} f_j (t_jᵀ F_i) t_j,
       ḟ_j = rate · ([j active] − f_j)   (first order, explicit Euler, rate 10 /s),

   so a guide the person is not following does not pull back along the rail they are
   following. F_rem is not the gradient of any storage: its power ẋ_rᵀ F_rem is paid from
   the energy tank (see :mod:`pvf_gym.control.tank`), and scaled down when the tank cannot
   pay. At a reset f = 0 (it fades in from the first tick).

Their second-order cart's "auto-completion" pull is not taken over: the carts here are the
paper's massless ones of eq. (7). State: [f_1 .. f_N].
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist.base import FloatArray

DEFAULTS: dict[str, float | str] = {"escape_factor": 20.0, "rate": 10.0}


def check(params: Mapping[str, float | str]) -> None:
    """Both finite and > 0."""
    for key in ("escape_factor", "rate"):
        v = float(params[key])
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{key}={v!r} must be a finite number > 0")


def pack(params: Mapping[str, float | str], lengths: FloatArray) -> FloatArray:
    """[escape_factor, rate]."""
    return np.array([float(params["escape_factor"]), float(params["rate"])])


def state_size(n: int) -> int:
    """[f_1 .. f_N]."""
    return n


def activations(distance: FloatArray, escape_factor: float) -> FloatArray:
    """s_i = exp(−a d_i), the absolute activation of each guide."""
    return np.exp(-escape_factor * distance)


def soft_weights(distance: FloatArray, escape_factor: float) -> tuple[FloatArray, FloatArray]:
    """(q, w): q = s/Σs as a softmax of −a d, w = s · q."""
    logits = -escape_factor * (distance - distance.min())
    q = np.exp(logits) / np.exp(logits).sum()
    return q, activations(distance, escape_factor) * q


def fade(f: FloatArray, active: int, rate: float, dt: float) -> FloatArray:
    """One explicit Euler step of ḟ_j = rate ([j active] − f_j)."""
    target = np.zeros_like(f)
    target[active] = 1.0
    return f + dt * rate * (target - f)


def tangent_removal(
    w: FloatArray, forces: FloatArray, jac_vm: FloatArray, f: FloatArray
) -> FloatArray:
    """F_rem = −Σ_i w_i Σ_{j≠i} f_j (t_jᵀ F_i) t_j, t_j the unit tangents (0 where J = 0)."""
    norm = np.linalg.norm(jac_vm, axis=1)
    t = np.divide(jac_vm, norm[:, None], out=np.zeros_like(jac_vm), where=norm[:, None] > 0.0)
    along = forces @ t.T  # [i, j] = t_jᵀ F_i
    mask = f[None, :] * (1.0 - np.eye(len(w)))
    return -np.einsum("i,ij,ij,jk->k", w, mask, along, t)


def reference(
    eps_sq: FloatArray, params: FloatArray, state: FloatArray, fresh: bool, dt: float
) -> tuple[FloatArray, FloatArray]:
    """(q, w), and the fade factors in ``state`` advanced (zeroed at a reset)."""
    q, w = soft_weights(np.sqrt(eps_sq), float(params[0]))
    if fresh:
        state[:] = 0.0
    else:
        state[:] = fade(state, int(np.argmax(q)), float(params[1]), dt)
    return q, w


@njit(cache=True, error_model="numpy")
def step(
    params: np.ndarray, state: np.ndarray, fresh: bool, dt: float, eps_sq: np.ndarray,
    q: np.ndarray, w: np.ndarray,
) -> None:  # fmt: skip
    """One compiled tick of :func:`reference`."""
    n = eps_sq.shape[0]
    a = params[0]
    near = np.inf
    for i in range(n):
        d = np.sqrt(eps_sq[i])
        if d < near:
            near = d
    total = 0.0
    for i in range(n):
        g = np.exp(-a * (np.sqrt(eps_sq[i]) - near))
        q[i] = g
        total += g
    active = 0
    for i in range(n):
        q[i] = q[i] / total
        w[i] = np.exp(-a * np.sqrt(eps_sq[i])) * q[i]
        if q[i] > q[active]:
            active = i
    for j in range(n):
        if fresh:
            state[j] = 0.0
        else:
            target = 1.0 if j == active else 0.0
            state[j] = state[j] + dt * params[1] * (target - state[j])


@njit(cache=True, error_model="numpy")
def removal_into(
    w: np.ndarray, forces: np.ndarray, jac_vm: np.ndarray, f: np.ndarray, out: np.ndarray
) -> None:
    """F_rem of :func:`tangent_removal` into ``out`` (3,); ``forces`` (N, 3) the F_i of eq. (9)."""
    n = w.shape[0]
    for r in range(3):
        out[r] = 0.0
    for j in range(n):
        if f[j] == 0.0:
            continue
        jn = np.sqrt(jac_vm[j, 0] ** 2 + jac_vm[j, 1] ** 2 + jac_vm[j, 2] ** 2)
        if jn == 0.0:
            continue
        t0, t1, t2 = jac_vm[j, 0] / jn, jac_vm[j, 1] / jn, jac_vm[j, 2] / jn
        acc = 0.0
        for i in range(n):
            if i != j and w[i] != 0.0:
                acc += w[i] * (t0 * forces[i, 0] + t1 * forces[i, 1] + t2 * forces[i, 2])
        c = f[j] * acc
        out[0] -= c * t0
        out[1] -= c * t1
        out[2] -= c * t2
