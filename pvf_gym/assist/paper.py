"""``paper``: the weights of Raiola et al. (ISIC 2015), eq. (21)-(22).

    g_i = exp(−½ ε_iᵀ Σ_i⁻¹ ε_i),   p_i = g_i / Σ_j g_j,   q_i = w_i = p_i.

The intent estimate and the applied weights are the same probability, so the weights sum to
one: the guides together always hold the wrist. No parameters, no state. The softmax
subtracts the smallest Mahalanobis² first (the ratio of eq. 21 is unchanged), so guides far
away give p ≈ 0 instead of 0/0; the compiled form does exactly the arithmetic of the kernel
before methods existed, so the env's results are unchanged bit for bit.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist.base import FloatArray

DEFAULTS: dict[str, float | str] = {}


def check(params: Mapping[str, float | str]) -> None:
    """No parameters, nothing to check."""


def pack(params: Mapping[str, float | str], lengths: FloatArray) -> FloatArray:
    """No parameters."""
    return np.zeros(0)


def state_size(n: int) -> int:
    """No state."""
    return 0


def probabilities(maha_sq: FloatArray) -> FloatArray:
    """Eq. (21)-(22): p = softmax(−½ Mahalanobis²)."""
    logits = -0.5 * (maha_sq - maha_sq.min())
    g = np.exp(logits)
    return g / g.sum()


def reference(maha_sq: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(q, w) = (p, p)."""
    p = probabilities(maha_sq)
    return p, p.copy()


@njit(cache=True, error_model="numpy")
def softmax_into(maha: np.ndarray, q: np.ndarray) -> None:
    """Eq. (21)-(22) into ``q``, in the kernel's historical order of operations."""
    best = np.inf
    for i in range(maha.shape[0]):
        if maha[i] < best:
            best = maha[i]
    total = 0.0
    for i in range(maha.shape[0]):
        g = np.exp(-0.5 * (maha[i] - best))
        q[i] = g
        total += g
    for i in range(maha.shape[0]):
        q[i] = q[i] / total


@njit(cache=True, error_model="numpy")
def normalise_logits(q: np.ndarray, top: float) -> None:
    """q ← exp(q − top) / Σ exp(q − top) in place: the softmax of logits whose largest is
    ``top`` (subtracted first, so no exp overflows), shared by the methods with logits."""
    total = 0.0
    for i in range(q.shape[0]):
        g = np.exp(q[i] - top)
        q[i] = g
        total += g
    for i in range(q.shape[0]):
        q[i] = q[i] / total


@njit(cache=True, error_model="numpy")
def step(maha: np.ndarray, q: np.ndarray, w: np.ndarray) -> None:
    """One compiled tick: q = w = p."""
    softmax_into(maha, q)
    for i in range(maha.shape[0]):
        w[i] = q[i]
