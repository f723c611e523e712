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

**Reading a push** (``inference="push"``). The path of the wrist is the robot's motion, not
the person's command: a wall that stops the wrist, or the shared start of several guides,
leaves the path the same whichever goal the push is aimed at (``scripts/
diagnose_straight_push.py``). In teleoperation the inference reads the user's command
(Javdani et al.: the user is noisily optimal for a cost, P(u | x, g) ∝ exp(−(Q_g(x, u) −
V_g(x))), the maximum-entropy model of Ziebart et al., AAAI 2008, and each command updates
log P(g) by −(Q_g − V_g)). Here the command is the operator's force F_h, and the step it
commands in one tick is the free wrist's under the controller's wrist damper b_w
(``ControllerGains.wrist_damping``): δ = ‖F_h‖ dt / b_w along û = F_h/‖F_h‖. With the cost
of the paper's free-space reaching, V_g(x) = ‖G_g − x‖ to guide g's end point G_g,
Q_g − V_g = δ + V_g(x + δû) − V_g(x) = δ (1 − cos θ_g) to first order, θ_g the angle
between the push and the direction to G_g: the minimum-angle predictor of shared control,
accumulated. So

    D_g ← D_g + δ (1 − cos θ_g),   P(g | F_h) ∝ exp(−β D_g),

Dragan & Srinivasa's detour C + V_g(x) − V_g(x₀) for the commanded path, with the same β.
A step without a push (F_h = 0) adds no evidence.

State: [C, V_1(x₀) .. V_N(x₀)] ("path"), [unused, D_1 .. D_N] ("push").
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from pvf_gym.assist.base import FloatArray
from pvf_gym.assist.paper import normalise_logits

DEFAULTS: dict[str, float | str] = {"beta": 50.0, "arbitration": "timid", "ramp": 0.5,
                                    "inference": "path"}  # fmt: skip
ARBITRATIONS = ("timid", "aggressive")
INFERENCES = ("path", "push")
"""What the goal inference reads: the wrist's path, or the operator's push (docstring)."""
HEAD = 5
"""Packed parameters before the guides' lengths: β, arbitration, ramp, inference, b_w."""


def check(params: Mapping[str, float | str]) -> None:
    """β > 0, ramp in (0, 1), arbitration one of ``ARBITRATIONS``, inference of ``INFERENCES``."""
    beta, ramp = float(params["beta"]), float(params["ramp"])
    if not (math.isfinite(beta) and beta > 0.0):
        raise ValueError(f"beta={beta!r} must be a finite number > 0 (1/m)")
    if not 0.0 < ramp < 1.0:
        raise ValueError(f"ramp={ramp!r} must lie in (0, 1)")
    if params["arbitration"] not in ARBITRATIONS:
        raise ValueError(
            f"arbitration={params['arbitration']!r}; valid: {', '.join(ARBITRATIONS)}"
        )
    if params["inference"] not in INFERENCES:
        raise ValueError(f"inference={params['inference']!r}; valid: {', '.join(INFERENCES)}")


def pack(
    params: Mapping[str, float | str], lengths: FloatArray, ends: FloatArray, wrist_damping: float
) -> FloatArray:
    """[β, arbitration (0 timid, 1 aggressive), ramp, inference (0 path, 1 push), b_w,
    L_1 .. L_N, G_1 .. G_N (3 each)]."""
    head = [float(params["beta"]), float(ARBITRATIONS.index(str(params["arbitration"]))),
            float(params["ramp"]), float(INFERENCES.index(str(params["inference"]))),
            float(wrist_damping)]  # fmt: skip
    return np.concatenate([head, lengths, np.asarray(ends, dtype=np.float64).ravel()])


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


def commanded_step(f_h: FloatArray, dt: float, wrist_damping: float) -> float:
    """δ = ‖F_h‖ dt / b_w, m: the step the push commands of the free wrist in one tick."""
    return float(np.linalg.norm(f_h)) * dt / wrist_damping


def push_detour(f_h: FloatArray, x_r: FloatArray, ends: FloatArray, step: float) -> FloatArray:
    """δ (1 − cos θ_g) per guide end G_g, θ_g the angle between F_h and G_g − x_r; 0 without
    a push, and for an end the wrist is at (no direction to it)."""
    force = float(np.linalg.norm(f_h))
    to = ends - x_r[None, :]
    dist = np.linalg.norm(to, axis=1)
    if force == 0.0:
        return np.zeros(len(ends))
    cos = np.where(dist > 0.0, to @ f_h / (force * np.where(dist > 0.0, dist, 1.0)), 1.0)
    return step * (1.0 - cos)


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
    state: FloatArray, fresh: bool, dt: float, x_r: FloatArray | None = None,
    f_h: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(q, w) = (P(g | ·), α P(g | ·)); advances ``state`` (module docstring's layout)."""
    n = len(eps_sq)
    if params[3] == 1.0:
        ends = params[HEAD + n :].reshape(n, 3)
        if fresh:
            state[:] = 0.0
        else:
            push = np.zeros(3) if f_h is None else f_h
            wrist = np.zeros(3) if x_r is None else x_r
            state[1:] += push_detour(push, wrist, ends, commanded_step(push, dt, float(params[4])))
        post = goal_posterior(0.0, state[1:], np.zeros(n), float(params[0]))
    else:
        v = cost_to_go(params[HEAD : HEAD + n], phases, eps_sq)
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
    phases: np.ndarray, xd: np.ndarray, x_r: np.ndarray, f_h: np.ndarray, q: np.ndarray,
    w: np.ndarray,
) -> None:  # fmt: skip
    """One compiled tick of :func:`reference`."""
    n = eps_sq.shape[0]
    beta = params[0]
    top = -np.inf
    if params[3] == 1.0:
        force = np.sqrt(f_h[0] * f_h[0] + f_h[1] * f_h[1] + f_h[2] * f_h[2])
        step = force * dt / params[4]
        for i in range(n):
            if fresh:
                state[1 + i] = 0.0
            elif force > 0.0:
                base = HEAD + n + 3 * i
                t0 = params[base] - x_r[0]
                t1 = params[base + 1] - x_r[1]
                t2 = params[base + 2] - x_r[2]
                dist = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                cos = (t0 * f_h[0] + t1 * f_h[1] + t2 * f_h[2]) / (force * dist) if dist > 0.0 else 1.0
                state[1 + i] += step * (1.0 - cos)
            logit = -beta * state[1 + i]
            q[i] = logit
            if logit > top:
                top = logit
        if fresh:
            state[0] = 0.0
    else:
        if fresh:
            state[0] = 0.0
        else:
            state[0] += dt * np.sqrt(xd[0] * xd[0] + xd[1] * xd[1] + xd[2] * xd[2])
        for i in range(n):
            v = params[HEAD + i] * (1.0 - phases[i]) + np.sqrt(eps_sq[i])
            if fresh:
                state[1 + i] = v
            logit = -beta * (state[0] + v - state[1 + i])
            q[i] = logit
            if logit > top:
                top = logit
    normalise_logits(q, top)
    best = 0.0
    for i in range(n):
        if q[i] > best:
            best = q[i]
    c = 1.0 if n == 1 else (best - 1.0 / n) / (1.0 - 1.0 / n)
    ramp = params[2]
    a = c / ramp if params[1] == 1.0 else (c - ramp) / (1.0 - ramp)
    a = 0.0 if a < 0.0 else (1.0 if a > 1.0 else a)
    for i in range(n):
        w[i] = a * q[i]
