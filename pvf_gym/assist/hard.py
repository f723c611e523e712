"""``hard``: all weight on the most probable guide, held with hysteresis.

The paper's probabilities p_i of eq. (21)-(22) are the intent estimate, q = p. The applied
weights go to a held guide h,

    w_i → 1 if i = h else 0,

and h changes only when another guide is clearly more probable (a Schmitt trigger),

    h ← argmax_i p_i   if   max_i p_i > p_h + margin,

so that near p_1 ≈ p_2 the held guide does not chatter from tick to tick. On the first tick
after a reset h = argmax p and w is its one-hot. A change of h cross-fades the weights to the
new one-hot over ``switch_time`` (first order, w ← w + (dt/τ)(onehot(h) − w), τ =
``switch_time``; 0 switches at once): a hard switch between guides 7 cm apart is a 49 N
force step at the paper's k, and a step of the guides' damping that the energy tank would
be credited for one tick early (``pvf stability`` saw H + T rise by 0.03 J at one such
step). This is the "hard" selection of the authors' later public code
(graiola/virtual-fixtures, ``mechanism_manager.cpp``, which normalises each guide's scale and
acts with the winner), with the hysteresis the issue asks for. State: [h, w_1 .. w_N].
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist import paper
from pvf_gym.assist.base import FloatArray

DEFAULTS: dict[str, float | str] = {"margin": 0.2, "switch_time": 0.05}


def check(params: Mapping[str, float | str]) -> None:
    """``margin`` in [0, 1) (a margin of 1 would never switch), ``switch_time`` in [0, 10] s."""
    m, tau = float(params["margin"]), float(params["switch_time"])
    if not 0.0 <= m < 1.0:
        raise ValueError(f"margin={m!r} must lie in [0, 1)")
    if not 0.0 <= tau <= 10.0:
        raise ValueError(f"switch_time={tau!r} must lie in [0, 10] s")


def pack(params: Mapping[str, float | str], lengths: FloatArray) -> FloatArray:
    """[margin, switch_time]."""
    return np.array([float(params["margin"]), float(params["switch_time"])])


def state_size(n: int) -> int:
    """[held guide, w_1 .. w_N]."""
    return 1 + n


def held_guide(p: FloatArray, held: int, margin: float, fresh: bool) -> int:
    """The Schmitt trigger: switch to argmax p only when it beats the held guide by ``margin``."""
    best = int(np.argmax(p))
    if fresh or p[best] > p[held] + margin:
        return best
    return held


def cross_fade(w: FloatArray, held: int, switch_time: float, dt: float, fresh: bool) -> FloatArray:
    """One step of w ← w + (dt/τ)(onehot(h) − w); the one-hot itself at a reset or τ ≤ dt."""
    target = np.eye(len(w))[held]
    if fresh or switch_time <= dt:
        return target
    return w + (dt / switch_time) * (target - w)


def reference(
    maha_sq: FloatArray, params: FloatArray, state: FloatArray, fresh: bool, dt: float
) -> tuple[FloatArray, FloatArray]:
    """(q, w) = (p, the weights on their way to the held guide's one-hot); advances ``state``."""
    p = paper.probabilities(maha_sq)
    h = held_guide(p, int(state[0]), float(params[0]), fresh)
    state[0] = h
    state[1:] = cross_fade(state[1:], h, float(params[1]), dt, fresh)
    return p, state[1:].copy()


@njit(cache=True, error_model="numpy")
def step(
    params: np.ndarray, state: np.ndarray, fresh: bool, dt: float, maha: np.ndarray,
    q: np.ndarray, w: np.ndarray,
) -> None:  # fmt: skip
    """One compiled tick of :func:`reference`."""
    paper.softmax_into(maha, q)
    n = maha.shape[0]
    best = 0
    for i in range(1, n):
        if q[i] > q[best]:
            best = i
    h = int(state[0])
    if fresh or q[best] > q[h] + params[0]:
        h = best
    state[0] = h
    jump = fresh or params[1] <= dt
    a = 1.0 if jump else dt / params[1]
    for i in range(n):
        target = 1.0 if i == h else 0.0
        wi = target if jump else state[1 + i] + a * (target - state[1 + i])
        state[1 + i] = wi
        w[i] = wi
