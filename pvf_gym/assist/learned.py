"""``learned``: a policy trained with stable-baselines3 sets the arbitration at the operator rate.

Why a policy over cues and not over guides: the number of guides differs between scenes (2
on the cupboard, 2-5 in the generated family), and a network whose outputs are one weight
per guide would fit one N only. So the policy chooses, once per operator step, how much
each of five per-guide cues counts and how stiff the assistance is, and the weights follow:

    logit_g = −½ (m_g − min_j m_j) + G Σ_k θ_k c_{g,k},
    q = softmax(logit),   α = clip(1 + θ_6, 0, 1),   w_g = α q_g,

with m_g the squared Mahalanobis distance of eq. (22) (so θ = 0 is the paper's method,
eq. 21), G = :data:`CUE_GAIN` and the cues c_g (:func:`cues`):

1. −‖x_vm,g − x_r‖ in cm, the distance to guide g's cart;
2. cos of the angle between the operator's force F_h and guide g's tangent J_vm,g;
3. cos of the angle between the wrist velocity and that tangent;
4. ṡ_g, the cart's phase velocity (1/s);
5. s_g, its phase.

The policy's input (:func:`observation`) is what a controller can know: the wrist velocity,
its displacement since the reset, F_h, the time since the reset, 1/N, and for the two guides
the paper ranks first their p, Mahalanobis² (capped) and five cues. It is an SB3 PPO
``MlpPolicy`` read without torch (:mod:`pvf_gym.numpy_policy`); its deterministic action,
clipped to [−1, 1] as SB3's ``predict`` clips it, is θ.

**The operator rate.** θ is chosen at the first tick of every env step, from the observation
of the tick before (the last of the previous step), and held for the step's ``frame_skip``
ticks; the weights follow the cues at every tick. The reset's tick holds θ = 0, the paper's
weights: nothing has been felt yet. Training (``agents.arbitration``) runs the same method
with ``drive="external"``: the trainer writes θ into the method's state before each step
and reads the observation from it after, so the policy is trained on exactly what it sees
when it drives.

**Passivity.** Only the weights are chosen here; the kernel charges their change to the
energy tank like any method's (``pvf_gym.control.tank``), and the method adds no force.

State: [ticks since reset, x_r at the reset (3), θ held (6), θ written by a trainer (6),
the last tick's observation (``N_OBS``)]. Packed parameters: [frame_skip, drive,
activation, number of layer sizes S, the S sizes, the layers as ``numpy_policy`` packs them].
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numba import njit

from pvf_gym.assist.base import FloatArray
from pvf_gym.assist.paper import normalise_logits
from pvf_gym.numpy_policy import ACTIVATIONS, _forward, read_actor
from pvf_gym.paths import asset_path

WEIGHTS_ASSET = "methods/learned/arbitration.zip"
"""The shipped policy, in ``assets/`` (written by ``pvf train-method``)."""
DEFAULTS: dict[str, float | str] = {"weights": "", "drive": "policy"}
DRIVES = ("policy", "external")
"""Who sets θ: the shipped (or given) policy, or a trainer writing it into the state."""

N_CUES = 5
N_ACTION = N_CUES + 1
TOP = 2
"""Guides the observation describes, the paper's most probable first."""
PER_GUIDE = 2 + N_CUES
N_GLOBAL = 11
N_OBS = N_GLOBAL + TOP * PER_GUIDE
CUE_GAIN = 5.0
"""Logit units per unit of θ·cue: a cue that differs by 1 between two guides can move
their odds by up to e⁵ ≈ 150 in one direction or the other."""
LENGTH_UNIT = 0.01
"""m per unit of the distance cue (cm, the unit the benchmark reports errors in)."""
FORCE_UNIT = 20.0
"""N per unit of the observed force: the straight push's cap of the benchmark."""
MAHA_CAP = 100.0
"""Mahalanobis² beyond which the observation no longer tells guides apart."""

S_TICK, S_START, S_THETA = 0, 1, 4
S_INPUT = S_THETA + N_ACTION
S_OBS = S_INPUT + N_ACTION
STATE_SIZE = S_OBS + N_OBS
P_TICKS, P_DRIVE, P_ACTIVATION, P_SIZES = 0, 1, 2, 3


def weights_path(params: Mapping[str, float | str]) -> Path:
    """The policy zip: ``params["weights"]``, or the shipped one when that is empty.

    A ValueError on one line when it does not exist, saying how to make one.
    """
    given = str(params["weights"])
    if given:
        path = Path(given)
        if not path.is_file():
            raise ValueError(f"weights={given!r}: no such file (an SB3 PPO zip from `pvf train-method`)")
        return path
    try:
        return asset_path(WEIGHTS_ASSET)
    except FileNotFoundError:
        raise ValueError(
            f"no trained weights shipped (assets/{WEIGHTS_ASSET} is missing): run "
            "`pvf train-method` or give assistance_params={'weights': 'FILE.zip'}"
        ) from None


def check(params: Mapping[str, float | str]) -> None:
    """``drive`` one of :data:`DRIVES`; with ``drive="policy"``, a readable policy of the
    right shape (its file named on failure)."""
    if params["drive"] not in DRIVES:
        raise ValueError(f"drive={params['drive']!r}; valid: {', '.join(DRIVES)}")
    if params["drive"] == "policy":
        _policy(weights_path(params))


@functools.lru_cache(maxsize=8)
def _policy(path: Path) -> tuple[str, tuple[int, ...], np.ndarray]:
    """(activation, layer sizes, packed layers) of the PPO zip at ``path``, read once per process."""
    actor, _, _ = read_actor(path, "ppo")
    if actor.sizes[0] != N_OBS or actor.sizes[-1] != N_ACTION:
        raise ValueError(
            f"{path}: the policy maps {actor.sizes[0]} observations to {actor.sizes[-1]} "
            f"actions; the learned arbitration needs {N_OBS} to {N_ACTION}"
        )
    return actor.activation, actor.sizes, actor.packed


def pack(params: Mapping[str, float | str], lengths: FloatArray, operator_ticks: int = 1) -> FloatArray:
    """[frame_skip, drive, activation, S, sizes, packed layers] (module docstring)."""
    drive = DRIVES.index(str(params["drive"]))
    if drive == 1:
        return np.array([float(operator_ticks), 1.0, 0.0, 0.0])
    activation, sizes, packed = _policy(weights_path(params))
    head = [float(operator_ticks), 0.0, float(ACTIVATIONS[activation]), float(len(sizes))]
    return np.concatenate([head, np.asarray(sizes, dtype=np.float64), packed])


def state_size(n: int) -> int:
    """The same for every N: the observation is of the top guides only."""
    return STATE_SIZE


def _cos(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cosine of a (3,) against b (N, 3); 0 where either has no length."""
    na = float(np.linalg.norm(a))
    nb = np.linalg.norm(b, axis=1)
    ok = (nb > 0.0) & (na > 0.0)
    return np.where(ok, b @ a / np.where(ok, na * nb, 1.0), 0.0)


def cues(
    eps_sq: FloatArray, phases: FloatArray, s_dot: FloatArray, jac_vm: FloatArray,
    xd: FloatArray, f_h: FloatArray,
) -> FloatArray:  # fmt: skip
    """The five cues of each guide (N, 5), in the module docstring's order."""
    return np.stack(
        [-np.sqrt(eps_sq) / LENGTH_UNIT, _cos(f_h, jac_vm), _cos(xd, jac_vm), s_dot, phases], axis=1
    )


def logits(maha: FloatArray, cue: FloatArray, theta: FloatArray) -> FloatArray:
    """−½ (m − min m) + G · cue θ[:5]: the paper's logits moved by the weighted cues."""
    return -0.5 * (maha - maha.min()) + CUE_GAIN * (cue @ theta[:N_CUES])


def weights(logit: FloatArray, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(q, w): q = softmax(logit), w = clip(1 + θ_6, 0, 1) q."""
    g = np.exp(logit - logit.max())
    q = g / g.sum()
    return q, min(max(1.0 + float(theta[N_CUES]), 0.0), 1.0) * q


def top_two(maha: FloatArray) -> tuple[int, int]:
    """The guides of the smallest and next smallest m (the first on ties); (0, 0) for N = 1."""
    order = np.argsort(maha, kind="stable")
    return int(order[0]), int(order[1] if len(order) > 1 else order[0])


def observation(
    x_r: FloatArray, start: FloatArray, xd: FloatArray, f_h: FloatArray, t: float,
    maha: FloatArray, cue: FloatArray,
) -> FloatArray:  # fmt: skip
    """The policy's input (``N_OBS``,): wrist velocity, displacement since the reset,
    F_h / :data:`FORCE_UNIT`, t, 1/N, then per top guide p, min(m, cap)/cap and its cues."""
    n = len(maha)
    p = np.exp(-0.5 * (maha - maha.min()))
    p /= p.sum()
    head = [xd, x_r - start, f_h / FORCE_UNIT, [t, 1.0 / n]]
    guides = [[p[i], min(maha[i], MAHA_CAP) / MAHA_CAP, *cue[i]] for i in top_two(maha)]
    return np.concatenate([np.concatenate(head), np.ravel(guides)])


def unpack_policy(params: FloatArray) -> tuple[int, FloatArray, FloatArray]:
    """(activation code, layer sizes, packed layers) from the packed parameters of ``drive="policy"``."""
    n_sizes = int(params[P_SIZES])
    start = P_SIZES + 1
    return int(params[P_ACTIVATION]), params[start : start + n_sizes], params[start + n_sizes :]


def policy_action(activation: int, sizes: FloatArray, packed: FloatArray, obs: FloatArray) -> FloatArray:
    """θ: the MLP's mean action on ``obs`` rounded to float32 (as SB3 feeds it), clipped to
    [−1, 1] (as ``predict`` clips it); numpy's reference of ``_forward``.

    Each layer sums its inputs' rows in input order, as ``_forward`` does, so the two agree
    to the last bits: a BLAS product would sum in another order, and with the policy's
    gains that difference reached the torque at 1e-11.
    """
    h = obs.astype(np.float32).astype(np.float64)
    at = 0
    n_layers = len(sizes) - 1
    for layer in range(n_layers):
        n_in, n_out = int(sizes[layer]), int(sizes[layer + 1])
        w = packed[at : at + n_in * n_out].reshape(n_in, n_out)
        acc = np.zeros(n_out)
        for j in range(n_in):
            acc += w[j] * h[j]
        h = acc + packed[at + n_in * n_out : at + n_in * n_out + n_out]
        if layer < n_layers - 1:
            h = np.tanh(h) if activation == 0 else np.maximum(h, 0.0)
        at += n_in * n_out + n_out
    return np.clip(h, -1.0, 1.0)


def reference(
    maha: FloatArray, eps_sq: FloatArray, phases: FloatArray, s_dot: FloatArray,
    jac_vm: FloatArray, xd: FloatArray, x_r: FloatArray, f_h: FloatArray, params: FloatArray,
    state: FloatArray, fresh: bool, dt: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """(q, w) of one tick; advances ``state`` (module docstring's layout)."""
    if fresh:
        state[S_TICK] = 0.0
        state[S_START : S_START + 3] = x_r
        state[S_THETA:S_INPUT] = 0.0
        state[S_OBS:] = 0.0
    tick = int(state[S_TICK])
    if params[P_DRIVE] == 1.0:
        state[S_THETA:S_INPUT] = 0.0 if fresh else state[S_INPUT:S_OBS]
    elif tick > 0 and (tick - 1) % int(params[P_TICKS]) == 0:
        state[S_THETA:S_INPUT] = policy_action(*unpack_policy(params), state[S_OBS:])
    theta = state[S_THETA:S_INPUT]
    cue = cues(eps_sq, phases, s_dot, jac_vm, xd, f_h)
    state[S_OBS:] = observation(x_r, state[S_START : S_START + 3], xd, f_h, tick * dt, maha, cue)
    state[S_TICK] = tick + 1
    return weights(logits(maha, cue, theta), theta)


@njit(cache=True, error_model="numpy")
def _cos_into(a0: float, a1: float, a2: float, b: np.ndarray) -> float:
    na = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    nb = np.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
    if na > 0.0 and nb > 0.0:
        return (a0 * b[0] + a1 * b[1] + a2 * b[2]) / (na * nb)
    return 0.0


@njit(cache=True, error_model="numpy")
def step(
    params: np.ndarray, state: np.ndarray, fresh: bool, dt: float, maha: np.ndarray,
    eps_sq: np.ndarray, phases: np.ndarray, s_dot: np.ndarray, jac_vm: np.ndarray,
    xd: np.ndarray, x_r: np.ndarray, f_h: np.ndarray, q: np.ndarray, w: np.ndarray,
) -> None:  # fmt: skip
    """One compiled tick of :func:`reference`."""
    n = q.shape[0]
    if fresh:
        state[S_TICK] = 0.0
        for r in range(3):
            state[S_START + r] = x_r[r]
        for k in range(N_ACTION):
            state[S_THETA + k] = 0.0
        for k in range(N_OBS):
            state[S_OBS + k] = 0.0
    tick = int(state[S_TICK])
    if params[P_DRIVE] == 1.0:
        for k in range(N_ACTION):
            state[S_THETA + k] = 0.0 if fresh else state[S_INPUT + k]
    elif tick > 0 and (tick - 1) % int(params[P_TICKS]) == 0:
        n_sizes = int(params[P_SIZES])
        sizes = np.empty(n_sizes, np.int64)
        for k in range(n_sizes):
            sizes[k] = int(params[P_SIZES + 1 + k])
        obs = np.empty((1, N_OBS))
        for k in range(N_OBS):
            obs[0, k] = np.float64(np.float32(state[S_OBS + k]))
        act = np.empty((1, N_ACTION))
        _forward(obs, sizes, params[P_SIZES + 1 + n_sizes :], int(params[P_ACTIVATION]), False,
                 np.zeros(N_ACTION), np.zeros(N_ACTION), act)  # fmt: skip
        for k in range(N_ACTION):
            a = act[0, k]
            state[S_THETA + k] = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)
    # Cues into a scratch (N, 5), logits into q, and the paper's p for the observation.
    cue = np.empty((n, N_CUES))
    best = np.inf
    for i in range(n):
        if maha[i] < best:
            best = maha[i]
    top = -np.inf
    for i in range(n):
        cue[i, 0] = -np.sqrt(eps_sq[i]) / LENGTH_UNIT
        cue[i, 1] = _cos_into(f_h[0], f_h[1], f_h[2], jac_vm[i])
        cue[i, 2] = _cos_into(xd[0], xd[1], xd[2], jac_vm[i])
        cue[i, 3] = s_dot[i]
        cue[i, 4] = phases[i]
        acc = 0.0
        for k in range(N_CUES):
            acc += cue[i, k] * state[S_THETA + k]
        logit = -0.5 * (maha[i] - best) + CUE_GAIN * acc
        q[i] = logit
        if logit > top:
            top = logit
    normalise_logits(q, top)
    alpha = 1.0 + state[S_THETA + N_CUES]
    alpha = 0.0 if alpha < 0.0 else (1.0 if alpha > 1.0 else alpha)
    for i in range(n):
        w[i] = alpha * q[i]
    # The observation of this tick, for the next operator step.
    i1 = 0
    for i in range(n):
        if maha[i] < maha[i1]:
            i1 = i
    i2 = i1
    if n > 1:
        i2 = 1 if i1 == 0 else 0
        for i in range(n):
            if i != i1 and maha[i] < maha[i2]:
                i2 = i
    p_total = 0.0
    for i in range(n):
        p_total += np.exp(-0.5 * (maha[i] - best))
    o = S_OBS
    for r in range(3):
        state[o + r] = xd[r]
        state[o + 3 + r] = x_r[r] - state[S_START + r]
        state[o + 6 + r] = f_h[r] / FORCE_UNIT
    state[o + 9] = tick * dt
    state[o + 10] = 1.0 / n
    for slot in range(TOP):
        i = i1 if slot == 0 else i2
        at = o + N_GLOBAL + slot * PER_GUIDE
        state[at] = np.exp(-0.5 * (maha[i] - best)) / p_total
        state[at + 1] = (maha[i] if maha[i] < MAHA_CAP else MAHA_CAP) / MAHA_CAP
        for k in range(N_CUES):
            state[at + 2 + k] = cue[i, k]
    state[S_TICK] = tick + 1


def set_input(state: FloatArray, theta: FloatArray) -> None:
    """Write θ (``N_ACTION``,) for the coming operator step (``drive="external"``)."""
    state[S_INPUT:S_OBS] = np.clip(theta, -1.0, 1.0)


def observation_of(state: FloatArray) -> FloatArray:
    """The observation the policy chooses the coming step's θ from (a copy)."""
    return state[S_OBS:].copy()
