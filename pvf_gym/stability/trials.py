"""Free-motion trials: start states, the recorded trace of one trial, shared constants."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym.assist import DEFAULT_METHOD

FloatArray = NDArray[np.float64]

FORMAT_VERSION = 2
"""2: the candidates are the storages "paper" and "full" (each plus the tank's energy)."""
CONVERGED_P = 0.99
"""A trial converged to guide i when its final p_i exceeds this: the weight of the other guides
is then below 1 %, so the arm rests where guide i alone holds it."""
P_SATURATED = 1e-6
"""Steps with p_1 p_2 below this are skipped by the condition-(20) and eq.-(25) checks."""
ABS_TOLERANCE = 1e-9
"""Absolute part of the per-step tolerance on a rise of a storage, J (round-off of sums)."""
TRACE_STRIDE = 5
"""Kept storage traces hold every 5th control step (100 Hz)."""
MAX_LISTED_RISES = 20
"""Per trial and storage, the first rising steps listed with their D (the count is complete)."""
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
CANDIDATES = ("paper", "full")
"""The storages checked: V of eq. (12) (``info["lyapunov"]``) and H = V + E_orientation +
E_posture (``info["energy"]``), each plus the tank's T (``info["tank_energy"]``)."""
DEFAULT_B_SWEEP = (200.0, 100.0, 50.0, 20.0, 10.0, 5.0, 2.0)


# --------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class GuideSurface:
    """The vertical surface through the mean horizontal path of the guides.

    ``path`` (S, 2) is the mean xy of the rails on the phase grid, ``arc`` (S,) its arc
    length (m); a point (u, z) of the surface is the path point at arc length u (extended
    straight beyond the ends) at height z. ``bounds`` = (u_min, u_max, z_min, z_max) of
    the rails, ``off_surface`` the largest horizontal distance of a rail from the path.
    """

    path: FloatArray
    arc: FloatArray
    bounds: tuple[float, float, float, float]
    off_surface: float

    def to_world(self, u: float, z: float) -> FloatArray:
        """The world point (3,) at surface coordinates (u, z)."""
        arc, path = self.arc, self.path
        if u <= arc[0]:
            d = path[1] - path[0]
            xy = path[0] + (u - arc[0]) * d / np.linalg.norm(d)
        elif u >= arc[-1]:
            d = path[-1] - path[-2]
            xy = path[-1] + (u - arc[-1]) * d / np.linalg.norm(d)
        else:
            xy = np.array([np.interp(u, arc, path[:, 0]), np.interp(u, arc, path[:, 1])])
        return np.array([xy[0], xy[1], z])

    def to_surface(self, points: FloatArray) -> FloatArray:
        """Surface coordinates (P, 2) of world points (P, 3): nearest path sample's u, and z."""
        pts = np.atleast_2d(points)
        d = np.linalg.norm(pts[:, None, :2] - self.path[None, :, :], axis=2)
        idx = np.argmin(d, axis=1)
        u = self.arc[idx].copy()
        # Beyond the ends, continue along the end tangents (as to_world does).
        for end, j0, j1 in ((0, 1, 0), (len(self.arc) - 1, -2, -1)):
            t = self.path[j1] - self.path[j0]
            t /= np.linalg.norm(t)
            sel = idx == end
            along = (pts[sel, :2] - self.path[end]) @ t
            u[sel] = self.arc[end] + np.where(along > 0.0, along, 0.0) * (1 if end else -1)
        return np.column_stack([u, pts[:, 2]])


def guide_surface(rails: Sequence[FloatArray]) -> GuideSurface:
    """Build the :class:`GuideSurface` of the env's rails (each (S, 3) on one phase grid)."""
    stack = np.stack([np.asarray(r, dtype=np.float64) for r in rails])
    path = stack[:, :, :2].mean(axis=0)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    off = max(
        float(np.min(np.linalg.norm(r[:, None, :2] - path[None], axis=2), axis=1).max())
        for r in stack
    )
    z = stack[:, :, 2]
    bounds = (float(arc[0]), float(arc[-1]), float(z.min()), float(z.max()))
    return GuideSurface(path=path, arc=arc, bounds=bounds, off_surface=off)


# --------------------------------------------------------------------------- trials
@dataclass(frozen=True)
class TrialConfig:
    """What a batch of trials shares.

    Attributes:
        k, b: guide stiffness (N/m) and damping (N·s/m) of eq. (9).
        frozen_phases: fixed virtual mechanisms (Section V.A) instead of moving ones.
        energy_tank: the env's ``energy_tank`` kwarg: weight changes that would raise the
            storage are paid from a tank (default bounds), so H + T is the storage.
        seconds: simulated time per trial, s.
        qvel_scale: initial joint velocities are uniform in ±qvel_scale rad/s.
        guides: the env's ``guides`` kwarg (None = shipped default, "spline", a path).
        region: (u_min, u_max, z_min, z_max) of start points on the guide surface, m;
            None = the rails' bounds widened by ``margin``.
        margin: widening of the default region, m.
        clearance: starts closer than this to the cupboard are redrawn, m.
        assistance_method, assistance_params: the env's kwargs of the same names: how
            "multi" weights the guides (``pvf_gym.assist``).
    """

    k: float = 700.0
    b: float = 50.0
    frozen_phases: bool = False
    energy_tank: bool = False
    seconds: float = 3.0
    qvel_scale: float = 0.1
    guides: str | None = None
    region: tuple[float, float, float, float] | None = None
    margin: float = 0.08
    clearance: float = 0.01
    assistance_method: str = DEFAULT_METHOD
    assistance_params: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        for name in ("k", "b", "seconds"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be > 0")
        if not self.qvel_scale >= 0.0:
            raise ValueError(f"qvel_scale={self.qvel_scale!r} must be >= 0")


@dataclass(frozen=True)
class TrialSpec:
    """One trial: its index, its own seed (drawn from the run's seed) and the config."""

    index: int
    seed: int
    config: TrialConfig
    keep_trace: bool = False


@dataclass
class Trace:
    """Per-control-step record of one trial (row n = the state after n control steps).

    ``V``, ``H``, ``T`` are the env's ``info["lyapunov"]``, ``info["energy"]`` and
    ``info["tank_energy"]``; ``p`` the probabilities of eq. (21), ``w`` the weights the
    controller applied (they lag ``p`` while the tank pays for a change), ``d_phi`` the
    env's own weight-change energy of that tick (0 without the tank), ``removal`` the work
    over the coming step of a method's force without a potential (``escape``'s tangent
    removal, ``controller.outputs.energy[E_REMOVAL]``; paid from the tank when it is on);
    ``tau`` the motor
    torque u − g(q) (the actuators add g); ``constrained`` any active MuJoCo constraint
    (contact or joint limit), ``saturated`` a clipped torque.
    """

    V: FloatArray
    H: FloatArray
    T: FloatArray
    p: FloatArray
    w: FloatArray
    d_phi: FloatArray
    removal: FloatArray
    s: FloatArray
    s_dot: FloatArray
    x: FloatArray
    q: FloatArray
    qd: FloatArray
    M: FloatArray
    J: FloatArray
    R: FloatArray
    tau: FloatArray
    means: FloatArray
    jac_vm: FloatArray
    cov: FloatArray
    contact: NDArray[np.bool_]
    constrained: NDArray[np.bool_]
    saturated: NDArray[np.bool_]


@dataclass(frozen=True)
class ModelConstants:
    """What the analysis needs besides the trace: gains, step, friction, held targets.

    ``K_R``/``D_R`` the rotational spring (N·m/rad) and damper (N·m·s/rad), ``K_q``/``D_q``
    the posture spring (N·m/rad) and self-motion damper (1/s), ``b_w`` the wrist damper
    (N·s/m). The dampers enter the analysis only through the recorded motor torque.
    """

    h: float
    k: float
    b: float
    damping: FloatArray
    q_posture: FloatArray
    R_des: FloatArray
    K_R: float
    D_R: float
    K_q: float
    D_q: float
    b_w: float
    energy_tank: bool


_ENVS: dict[tuple[Any, ...], Any] = {}


def _make_env(config: TrialConfig) -> Any:
    """One env per distinct config and process, reused across that process's trials."""
    params = tuple(sorted((config.assistance_params or {}).items()))
    key = (
        config.k, config.b, config.frozen_phases, config.energy_tank, config.guides,
        config.assistance_method, params,
    )  # fmt: skip
    if key not in _ENVS:
        import gymnasium as gym

        import pvf_gym

        steps = int(round(config.seconds / 0.002)) + 10
        _ENVS[key] = gym.make(
            pvf_gym.ENV_ID, assistance="multi", guides=config.guides, k=config.k, b=config.b,
            frozen_phases=config.frozen_phases, energy_tank=config.energy_tank, frame_skip=1,
            max_episode_steps=10 * steps, assistance_method=config.assistance_method,
            assistance_params=config.assistance_params,
        )  # fmt: skip
    return _ENVS[key]


def _start_state(env: Any, spec: TrialSpec, rng: np.random.Generator) -> tuple[Any, int]:
    """Reset ``env`` at a random reachable, collision-free start; returns (info, redraws)."""
    cfg = spec.config
    u_env = env.unwrapped
    surface = guide_surface(u_env.rails)
    if cfg.region is None:
        u0, u1, z0, z1 = surface.bounds
        region = (u0 - cfg.margin, u1 + cfg.margin, z0 - cfg.margin, z1 + cfg.margin)
    else:
        region = cfg.region
    nv = u_env.scene.model.nv
    for attempt in range(200):
        u = rng.uniform(region[0], region[1])
        z = rng.uniform(region[2], region[3])
        qvel = rng.uniform(-cfg.qvel_scale, cfg.qvel_scale, nv)
        try:
            _, info = env.reset(
                seed=int(rng.integers(2**31)),
                options={"wrist_position": surface.to_world(u, z), "qvel": qvel},
            )
        except ValueError:
            continue
        if u_env.scene.min_clearance()[0] >= cfg.clearance:
            return info, attempt
    raise RuntimeError(f"trial {spec.index}: no reachable collision-free start in 200 draws")


def record_trial(spec: TrialSpec) -> tuple[Trace, ModelConstants, dict[str, Any]]:
    """Run one free-motion trial at the control rate and record every step.

    Returns the trace, the constants the analysis needs, and the start description.
    """
    from pvf_gym.control.interface import E_REMOVAL, E_WEIGHTS

    cfg = spec.config
    rng = np.random.default_rng(spec.seed)
    env = _make_env(cfg)
    info, redraws = _start_state(env, spec, rng)
    u = env.unwrapped
    scene, ctrl, data = u.scene, u.controller, u.scene.data
    nv = scene.model.nv
    n_steps = int(round(cfg.seconds / scene.dt))
    n_g = len(u.guide_names)
    rows = n_steps + 1
    tr = Trace(
        V=np.zeros(rows), H=np.zeros(rows), T=np.zeros(rows), p=np.zeros((rows, n_g)),
        w=np.zeros((rows, n_g)), d_phi=np.zeros(rows), removal=np.zeros(rows),
        s=np.zeros((rows, n_g)),
        s_dot=np.zeros((rows, n_g)), x=np.zeros((rows, 3)), q=np.zeros((rows, nv)),
        qd=np.zeros((rows, nv)), M=np.zeros((rows, nv, nv)), J=np.zeros((rows, 6, nv)),
        R=np.zeros((rows, 3, 3)), tau=np.zeros((rows, nv)), means=np.zeros((rows, n_g, 3)),
        jac_vm=np.zeros((rows, n_g, 3)), cov=np.zeros((rows, n_g, 3, 3)),
        contact=np.zeros(rows, dtype=bool), constrained=np.zeros(rows, dtype=bool),
        saturated=np.zeros(rows, dtype=bool),
    )  # fmt: skip
    start = {
        "wrist_position": np.asarray(info["ee_position"]).tolist(),
        "qvel": data.qvel.tolist(),
        "redraws": redraws,
    }
    zero = np.zeros(3, dtype=np.float32)
    evaluate = u.guides.evaluate
    n_done = 0
    for n in range(rows):
        if n > 0:
            _, _, terminated, truncated, info = env.step(zero)
            if info["physics_error"]:
                raise RuntimeError(f"trial {spec.index}: physics error at step {n}")
        tr.V[n] = info["lyapunov"]
        tr.H[n] = info["energy"]
        tr.T[n] = info["tank_energy"]
        tr.p[n] = info["guide_probabilities"]
        tr.w[n] = ctrl.weights
        tr.d_phi[n] = ctrl.outputs.energy[E_WEIGHTS]
        tr.removal[n] = ctrl.outputs.energy[E_REMOVAL]
        tr.s[n] = info["guide_phases"]
        tr.s_dot[n] = ctrl.phase_velocities
        tr.x[n] = info["ee_position"]
        tr.q[n] = data.qpos
        tr.qd[n] = data.qvel
        scene.mass_matrix(tr.M[n])
        scene.wrist_jacobian(tr.J[n, :3], tr.J[n, 3:])
        tr.R[n] = scene.wrist_rotation
        tr.tau[n] = ctrl.torque
        tr.means[n], tr.jac_vm[n], tr.cov[n] = evaluate(tr.s[n])
        tr.contact[n] = info["collision"]
        tr.constrained[n] = data.nefc > 0
        tr.saturated[n] = info["torque_saturated"]
        n_done = n + 1
        if n > 0 and (terminated or truncated):
            break
    if n_done < rows:
        for name in Trace.__dataclass_fields__:
            setattr(tr, name, getattr(tr, name)[:n_done])
    g = ctrl.gains
    consts = ModelConstants(
        h=scene.dt, k=g.k, b=g.b, damping=scene.model.dof_damping.copy(),
        q_posture=ctrl.q_posture.copy(), R_des=ctrl.R_des.copy(),
        K_R=g.orientation_stiffness, D_R=g.orientation_damping, K_q=g.posture_stiffness,
        D_q=g.posture_damping, b_w=g.wrist_damping, energy_tank=ctrl.tank_config.enabled,
    )  # fmt: skip
    start["names"] = u.guide_names
    return tr, consts, start
