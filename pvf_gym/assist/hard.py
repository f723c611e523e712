"""``hard``: all weight on the most probable guide, held with hysteresis.

The paper's probabilities p_i of eq. (21)-(22) are the intent estimate, q = p. The applied
weights are one-hot on a held guide h,

    w_i = 1 if i = h else 0,

and h changes only when another guide is clearly more probable (a Schmitt trigger),

    h ← argmax_i p_i   if   max_i p_i > p_h + margin,

so that near p_1 ≈ p_2 the held guide does not chatter from tick to tick. On the first tick
after a reset h = argmax p. This is the "hard" selection of the authors' later public code
(graiola/virtual-fixtures, ``mechanism_manager.cpp``, which normalises each guide's scale
and acts with the winner), with the hysteresis the issue asks for. With ``margin`` = 0 it is
a plain argmax. State: [h].
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist import paper
from pvf_gym.assist.base import FloatArray

DEFAULTS: dict[str, float | str] = {"margin": 0.2}


def check(params: Mapping[str, float | str]) -> None:
    """``margin`` in [0, 1): a margin of 1 would never switch."""
    m = float(params["margin"])
    if not 0.0 <= m < 1.0:
        raise ValueError(f"hard: margin={m!r} must lie in [0, 1)")


def pack(params: Mapping[str, float | str], lengths: FloatArray) -> FloatArray:
    """[margin]."""
    return np.array([float(params["margin"])])


def state_size(n: int) -> int:
    """[held guide]."""
    return 1


def held_guide(p: FloatArray, held: int, margin: float, fresh: bool) -> int:
    """The Schmitt trigger: switch to argmax p only when it beats the held guide by ``margin``."""
    best = int(np.argmax(p))
    if fresh or p[best] > p[held] + margin:
        return best
    return held


def reference(
    maha_sq: FloatArray, params: FloatArray, state: FloatArray, fresh: bool
) -> tuple[FloatArray, FloatArray]:
    """(q, w) = (p, one-hot of the held guide); advances ``state``."""
    p = paper.probabilities(maha_sq)
    h = held_guide(p, int(state[0]), float(params[0]), fresh)
    state[0] = h
    return p, np.eye(len(p))[h]


@njit(cache=True, error_model="numpy")
def step(
    params: np.ndarray, state: np.ndarray, fresh: bool, maha: np.ndarray, q: np.ndarray,
    w: np.ndarray,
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
    for i in range(n):
        w[i] = 1.0 if i == h else 0.0
