"""``confidence``: the paper's weights scaled by the recognition confidence.

    q_i = p_i (eq. 21-22),   c = 1 − H(p) / log N,   H(p) = −Σ_i p_i log p_i,
    w_i = c^power · p_i.

c is 1 when one guide holds all the probability and 0 when all are equally likely (the
normalised entropy, with 0 log 0 = 0), so a person whose intent is not yet recognised
feels no guide at all, and the stiffness k Σ w_i rises as recognition firms up. With one
guide c = 1. ``power`` (default 1) shapes the ramp: above 1 the guides wait for a firmer
recognition. Changes of c change the stored potential and are paid from the energy tank
like any weight change. No state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist import paper
from pvf_gym.assist.base import FloatArray

DEFAULTS: dict[str, float | str] = {"power": 1.0}


def check(params: Mapping[str, float | str]) -> None:
    """``power`` > 0 and finite."""
    v = float(params["power"])
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"power={v!r} must be a finite number > 0")


def pack(params: Mapping[str, float | str], lengths: FloatArray) -> FloatArray:
    """[power]."""
    return np.array([float(params["power"])])


def state_size(n: int) -> int:
    """No state."""
    return 0


def normalised_confidence(p: FloatArray) -> float:
    """c = 1 − H(p)/log N, with 0 log 0 = 0; 1 for N = 1."""
    n = len(p)
    if n == 1:
        return 1.0
    nz = p[p > 0.0]
    entropy = float(-(nz * np.log(nz)).sum())
    return max(0.0, 1.0 - entropy / math.log(n))


def reference(maha_sq: FloatArray, params: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(q, w) = (p, c^power p)."""
    p = paper.probabilities(maha_sq)
    return p, normalised_confidence(p) ** float(params[0]) * p


@njit(cache=True, error_model="numpy")
def step(params: np.ndarray, maha: np.ndarray, q: np.ndarray, w: np.ndarray) -> None:
    """One compiled tick of :func:`reference`."""
    paper.softmax_into(maha, q)
    n = maha.shape[0]
    c = 1.0
    if n > 1:
        entropy = 0.0
        for i in range(n):
            if q[i] > 0.0:
                entropy -= q[i] * np.log(q[i])
        c = max(0.0, 1.0 - entropy / np.log(n))
    scale = c ** params[0]
    for i in range(n):
        w[i] = scale * q[i]
