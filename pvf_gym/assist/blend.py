"""``blend``: policy blending with goal inference, as a stiffness arbitration.

After Dragan & Srinivasa, "A policy-blending formalism for shared control", IJRR 32(7),
2013, and Javdani, Srinivasa & Bagnell, "Shared autonomy via hindsight optimization",
RSS 2015. Their robot predicts the user's goal from the path so far and blends its own
policy in by an arbitration α(confidence); in co-manipulation the analogue of α is the
stiffness scale of the guides' springs (every weight change goes through the energy tank).

**Goal inference.** With C(ξ) the length of the wrist's path since the reset and V_g(x) the
distance still to go along guide g,

    P(g | ξ) ∝ exp(−β (C(ξ) + V_g(x))) / exp(−β V_g(x₀)) · P(g),   P(g) uniform,

the probability that the path so far is the start of an optimal path to g (their eq. for
P(ξ_{S→U} | g), normalised over the goals; C is common to every goal, so it cancels in
the normalisation but not in the likelihood C + V_g(x) − V_g(x₀) ≥ 0, the detour towards
g). V_g(x) = L_g (1 − s_g) + ‖x_vm,g − x_r‖: the rail's remaining length, with L_g the
length of guide g's mean (the rails are parameterised by arc length, so length ∝ phase),
plus the distance to its cart. β (1/m) converts metres of detour into log-odds.

**Arbitration.** The confidence c = (max_g P − 1/N) / (1 − 1/N) (0 when every goal is as
likely, 1 when one is certain; 1 for N = 1), and their two ramps:

    timid:      α = clip((c − r) / (1 − r), 0, 1)   (assists only once confident),
    aggressive: α = clip(c / r, 0, 1)                (full assistance from c = r on),

with r = ``ramp``. Applied weights w_g = α · P(g | ξ); the intent estimate q = P(g | ξ).
Javdani et al.'s ``BlendPolicy`` likewise passes the user through until it is confident.
State: [C, V_1(x₀) .. V_N(x₀)].
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist.base import FloatArray

DEFAULTS: dict[str, float | str] = {"beta": 50.0, "arbitration": "timid", "ramp": 0.5}
ARBITRATIONS = ("timid", "aggressive")


def check(params: Mapping[str, float | str]) -> None:
    """β > 0, ramp in (0, 1), arbitration one of ``ARBITRATIONS``."""
    beta, ramp = float(params["beta"]), float(params["ramp"])
    if not (math.isfinite(beta) and beta > 0.0):
        raise ValueError(f"beta={beta!r} must be a finite number > 0 (1/m)")
    if not 0.0 < ramp < 1.0:
        raise ValueError(f"ramp={ramp!r} must lie in (0, 1)")
    if params["arbitration"] not in ARBITRATIONS:
        raise ValueError(
            f"arbitration={params['arbitration']!r}; valid: {', '.join(ARBITRATIONS)}"
        )


def pack(params: Mapping[str, float | str], lengths: FloatArray) -> FloatArray:
    """[β, arbitration code (0 timid, 1 aggressive), ramp, L_1 .. L_N]."""
    code = float(ARBITRATIONS.index(str(params["arbitration"])))
    return np.concatenate([[float(params["beta"]), code, float(params["ramp"])], lengths])


def state_size(n: int) -> int:
    """[C, V_1(x₀) .. V_N(x₀)]."""
    return 1 + n


def cost_to_go(lengths: FloatArray, phases: FloatArray, eps_sq: FloatArray) -> FloatArray:
    """V_g(x) = L_g (1 − s_g) + ‖x_vm,g − x_r‖, m."""
    return lengths * (1.0 - phases) + np.sqrt(eps_sq)


def goal_posterior(path_length: float, v_now: FloatArray, v_start: FloatArray, beta: float) -> FloatArray:
    """P(g | ξ) ∝ exp(−β (C + V_g(x))) / exp(−β V_g(x₀)), uniform prior, as a softmax."""
    logits = -beta * (path_length + v_now - v_start)
    g = np.exp(logits - logits.max())
    return g / g.sum()


def confidence(posterior: FloatArray) -> float:
    """c = (max P − 1/N) / (1 − 1/N); 1 for one goal."""
    n = len(posterior)
    return 1.0 if n == 1 else (float(posterior.max()) - 1.0 / n) / (1.0 - 1.0 / n)


def arbitration(c: float, aggressive: bool, ramp: float) -> float:
    """α(c): the timid ramp rises from c = ramp to 1, the aggressive one from 0 to ramp."""
    a = c / ramp if aggressive else (c - ramp) / (1.0 - ramp)
    return min(max(a, 0.0), 1.0)


def reference(
    eps_sq: FloatArray, phases: FloatArray, xd_r: FloatArray, params: FloatArray,
    state: FloatArray, fresh: bool, dt: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(q, w) = (P(g | ξ), α P(g | ξ)); advances C and keeps V(x₀) in ``state``."""
    v = cost_to_go(params[3:], phases, eps_sq)
    if fresh:
        state[0] = 0.0
        state[1:] = v
    else:
        state[0] += dt * float(np.linalg.norm(xd_r))
    post = goal_posterior(float(state[0]), v, state[1:], float(params[0]))
    alpha = arbitration(confidence(post), params[1] == 1.0, float(params[2]))
    return post, alpha * post


@njit(cache=True, error_model="numpy")
def step(
    params: np.ndarray, state: np.ndarray, fresh: bool, dt: float, eps_sq: np.ndarray,
    phases: np.ndarray, xd: np.ndarray, q: np.ndarray, w: np.ndarray,
) -> None:  # fmt: skip
    """One compiled tick of :func:`reference`."""
    n = eps_sq.shape[0]
    beta = params[0]
    if fresh:
        state[0] = 0.0
    else:
        state[0] += dt * np.sqrt(xd[0] * xd[0] + xd[1] * xd[1] + xd[2] * xd[2])
    top = -np.inf
    for i in range(n):
        v = params[3 + i] * (1.0 - phases[i]) + np.sqrt(eps_sq[i])
        if fresh:
            state[1 + i] = v
        logit = -beta * (state[0] + v - state[1 + i])
        q[i] = logit
        if logit > top:
            top = logit
    total = 0.0
    for i in range(n):
        g = np.exp(q[i] - top)
        q[i] = g
        total += g
    best = 0.0
    for i in range(n):
        q[i] = q[i] / total
        if q[i] > best:
            best = q[i]
    c = 1.0 if n == 1 else (best - 1.0 / n) / (1.0 - 1.0 / n)
    ramp = params[2]
    a = c / ramp if params[1] == 1.0 else (c - ramp) / (1.0 - ramp)
    a = 0.0 if a < 0.0 else (1.0 if a > 1.0 else a)
    for i in range(n):
        w[i] = a * q[i]
