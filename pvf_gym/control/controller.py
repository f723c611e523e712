"""The parallel virtual-guide controller as an object: gains, modes, buffers, one tick.

:class:`ParallelGuideController` owns the carts' phases, the applied weights, the energy
tank and the preallocated arrays the compiled tick writes into, all as the named tuples of
:mod:`pvf_gym.control.interface`. It knows nothing of MuJoCo: the caller passes the wrist
state, Jacobians, inertia and gravity torque as arrays, and the guide evaluation at
:attr:`ParallelGuideController.phases`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym import assist
from pvf_gym.assist import AssistanceChoice, MethodInputs, check_outputs
from pvf_gym.control import equations as eq
from pvf_gym.control import interface as ifc
from pvf_gym.control import kernel
from pvf_gym.control.interface import (
    ControllerState,
    GuideEval,
    RobotState,
    TickOutputs,
    TickParams,
)
from pvf_gym.control.tank import check_tank_bounds

FloatArray = NDArray[np.float64]

ASSISTANCE_MODES = ("none", "single", "multi")
_MODE_CODES = {"none": ifc.MODE_NONE, "single": ifc.MODE_SINGLE, "multi": ifc.MODE_MULTI}


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the controller, in SI units.

    Attributes:
        k: guide spring stiffness of eq. (3)/(9), N/m. The paper's value, 700.
        b: guide damping of eq. (3)/(9), N·s/m. The paper's value, 50.
        b_vm_max: B_vm,max of eq. (8), N·s·m (the units of b·‖J_vm‖²): damping of the
            phase where the rail stalls.
        b_vm_gamma: γ of eq. (8), m² (the units of ‖J_vm‖²): above it b_vm is negligible.
            The cupboard guides have ‖J_vm‖² ≈ 0.3-1 m², so 0.01 m² only acts near a stall.
        orientation_stiffness: K_R of the wrist's rotational spring, N·m/rad. With the
            wrist's rotational inertia of 0.04-0.27 kg·m² at home it gives 12-33 rad/s.
        orientation_damping: D_R, N·m·s/rad (damping ratio 0.6-1.6 over those modes).
        posture_stiffness: K_q of the joint-space posture spring, N·m/rad. 0 by default,
            because it pulls the wrist too (see :mod:`pvf_gym.control.redundancy`).
        posture_damping: D_q of the self-motion damper, 1/s: the rate at which it takes the
            elbow's self-motion out (the damper is −D_q M N q̇).
        wrist_damping: b_w of the isotropic wrist damper, N·s/m: with the two dampers
            above it lets every mode of the free arm settle (see
            :func:`~pvf_gym.control.redundancy.wrist_damping_torque`).
    """

    k: float = 700.0
    b: float = 50.0
    b_vm_max: float = 5.0
    b_vm_gamma: float = 0.01
    orientation_stiffness: float = 40.0
    orientation_damping: float = 4.0
    posture_stiffness: float = 0.0
    posture_damping: float = 8.0
    wrist_damping: float = 20.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"gain {name}={value!r} must be finite and >= 0")
        for name in ("k", "b", "b_vm_gamma"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"gain {name}={getattr(self, name)!r} must be > 0")


@dataclass(frozen=True)
class TankConfig:
    """The energy tank of :mod:`pvf_gym.control.tank`: off by default, bounds in J.

    The guide potential ½ k ‖ε‖² is 0.9 J at 5 cm and the paper's k; a switch between
    guides 5-10 cm apart moves a few J. The defaults let a full tank pay for one such switch
    and refill from the dampers (about 0.5 W at hand speeds) within seconds.
    """

    enabled: bool = False
    minimum: float = 0.05
    maximum: float = 2.0
    initial: float = 1.0

    def __post_init__(self) -> None:
        check_tank_bounds(self.minimum, self.maximum, self.initial)


def check_mode(mode: str) -> str:
    """Return ``mode`` if it is an assistance mode, else raise listing the valid ones."""
    if mode not in ASSISTANCE_MODES:
        raise ValueError(f"unknown assistance mode {mode!r}; valid modes: {ASSISTANCE_MODES}")
    return mode


class ParallelGuideController:
    """N virtual mechanisms coupled to the wrist, weighted by their probabilities.

    Assistance modes (Fig. 4 of the paper):

    * ``"none"``: gravity compensation only. The carts still slide (eq. 7) and the
      probabilities are still computed, so the recognition the multi controller *would*
      make is observable, but no guide force is applied.
    * ``"single"``: only the guide ``active`` acts, with weight 1.
    * ``"multi"``: all guides act, weighted by the assistance method: by default
      ``"paper"``, p_i of eq. (21)-(22); see :mod:`pvf_gym.assist` for the others.

    The method also gives the intent estimate (:attr:`probabilities`) in every mode. A
    built-in method runs inside the compiled tick; a Python one (``MODULE:FACTORY``) is
    called by :meth:`tick` before the kernel, which then takes its q and w as they are.
    ``guide_lengths`` (N,) are the guides' lengths in m, which ``blend`` needs (default 1),
    and ``guide_ends`` (N, 3) their end points, its goals when it reads a push's direction
    (``blend?inference=push``; default zeros). ``operator_ticks`` is the number of ticks
    per operator step (the env's ``frame_skip``), the rate ``learned`` sets its arbitration at.

    With ``frozen_phases`` the carts stay where they start (ṡ = 0, so ẋ_vm = 0): the
    "virtual mechanisms with fixed positions" of Section V.A, for stability studies.
    ``coriolis_compensation`` adds C q̇ to the paper's g(q), for comparison only: it breaks
    the skew-symmetry step of eq. (15)-(16). With the tank enabled, weight changes that
    would raise the storage are paid from it (:mod:`pvf_gym.control.tank`).

    In every mode the torque also holds the tool orientation and damps the elbow's
    self-motion, passively (see :mod:`pvf_gym.control.redundancy`). Gravity itself is
    applied by the actuators (MuJoCo's gravcomp), so :attr:`torque` is u − g(q).
    """

    def __init__(
        self,
        n_guides: int,
        torque_limits: FloatArray,
        dt: float,
        gains: ControllerGains | None = None,
        mode: str = "multi",
        active: int = 0,
        frozen_phases: bool = False,
        coriolis_compensation: bool = False,
        tank: TankConfig | None = None,
        method: str = assist.DEFAULT_METHOD,
        method_params: Mapping[str, Any] | None = None,
        guide_lengths: FloatArray | None = None,
        guide_ends: FloatArray | None = None,
        operator_ticks: int = 1,
    ) -> None:
        if n_guides < 1:
            raise ValueError(f"n_guides={n_guides} must be >= 1")
        self.method: AssistanceChoice = assist.resolve(method, method_params)
        lengths = np.ones(n_guides) if guide_lengths is None else np.asarray(guide_lengths, float)
        if lengths.shape != (n_guides,) or not np.all(np.isfinite(lengths) & (lengths > 0)):
            raise ValueError(
                f"guide_lengths must be {n_guides} finite lengths > 0 m, got {guide_lengths!r}"
            )
        if not dt > 0.0:
            raise ValueError(f"dt={dt!r} must be > 0")
        self.gains = gains if gains is not None else ControllerGains()
        self.tank_config = tank if tank is not None else TankConfig()
        self.torque_limits = np.ascontiguousarray(torque_limits, dtype=np.float64)
        nv = self.torque_limits.shape[0]
        self.n_guides = n_guides
        self.dt = float(dt)
        self.frozen_phases = bool(frozen_phases)
        self.coriolis_compensation = bool(coriolis_compensation)
        g, t = self.gains, self.tank_config
        # Plain floats and bools whatever the caller passed (k=700 or 700.0): each type mix
        # would be its own compiled version, and versions may round differently.
        gains = (
            g.k, g.b, g.b_vm_max, g.b_vm_gamma, g.orientation_stiffness, g.orientation_damping,
            g.posture_stiffness, g.posture_damping, g.wrist_damping, self.dt,
        )  # fmt: skip
        self.params = TickParams(
            *(float(v) for v in gains), self.frozen_phases, self.coriolis_compensation,
            bool(t.enabled), float(t.minimum), float(t.maximum),
        )  # fmt: skip
        self.state = ControllerState(
            np.zeros(n_guides), np.zeros(n_guides), np.zeros(1),
            np.zeros(ifc.N_MODE, dtype=np.int64), np.zeros(nv), np.eye(3),
            self.method.pack(lengths, self._checked_ends(guide_ends, n_guides), g.wrist_damping,
                             operator_ticks),
            np.zeros(self.method.state_size(n_guides)),
        )  # fmt: skip
        self.state.mode[ifc.M_METHOD] = self.method.code
        self.outputs: TickOutputs = ifc.new_outputs(n_guides, nv)
        self.workspace = ifc.new_workspace(nv)
        self.set_mode(mode, active)
        self.reset(np.zeros(nv), np.eye(3))

    @staticmethod
    def _checked_ends(ends: FloatArray | None, n_guides: int) -> FloatArray:
        """``guide_ends`` as a (N, 3) float array (zeros when None), or a ValueError."""
        out = np.zeros((n_guides, 3)) if ends is None else np.asarray(ends, dtype=np.float64)
        if out.shape != (n_guides, 3) or not np.all(np.isfinite(out)):
            raise ValueError(f"guide_ends must be {n_guides} finite points (N, 3), got {ends!r}")
        return out

    # ---------------------------------------------------------------- configuration
    def set_mode(self, mode: str, active: int = 0) -> None:
        """Choose the assistance mode; ``active`` is the guide index used by "single"."""
        code = _MODE_CODES[check_mode(mode)]
        if not 0 <= active < self.n_guides:
            raise ValueError(f"active guide {active} out of range [0, {self.n_guides})")
        self.state.mode[ifc.M_MODE] = code
        self.state.mode[ifc.M_ACTIVE] = active

    @property
    def mode(self) -> str:
        """The assistance mode (stored once, as a code in ``state.mode``)."""
        return ASSISTANCE_MODES[int(self.state.mode[ifc.M_MODE])]

    @property
    def active(self) -> int:
        """Index of the guide used by "single"."""
        return int(self.state.mode[ifc.M_ACTIVE])

    def reset(
        self, q_posture: FloatArray, R_des: FloatArray, phases: FloatArray | None = None
    ) -> None:
        """Start an episode: posture and orientation to hold, carts' phases (default 0), full tank.

        The first tick after a reset takes the weights the mode asks for and leaves the tank
        as it is: there is no earlier weight to change from, and no step taken yet, so
        ``info["tank_energy"]`` after ``reset`` is ``tank_initial``.
        """
        st = self.state
        st.q_posture[:] = q_posture
        st.R_des[:] = R_des
        st.phases[:] = 0.0 if phases is None else phases
        st.weights[:] = 0.0
        st.tank[0] = self.tank_config.initial if self.tank_config.enabled else 0.0
        st.mode[ifc.M_FRESH] = 1
        st.method_state[:] = 0.0
        if self.method.python is not None:
            self.method.python.reset(self.n_guides)
        for buf in self.outputs:
            buf[...] = 0.0

    @property
    def compiled(self) -> bool:
        """Whether the assistance method runs inside the compiled tick (no Python per tick)."""
        return self.method.compiled

    # ---------------------------------------------------------------- the tick
    def robot_state(
        self,
        x_r: FloatArray,
        R: FloatArray,
        jacp: FloatArray,
        jacr: FloatArray,
        M: FloatArray,
        gravity: FloatArray,
        bias: FloatArray,
        q: FloatArray,
        qd: FloatArray,
        minv_jt: FloatArray | None = None,
    ) -> RobotState:
        """The :class:`RobotState` of an arm state for :meth:`tick`, with this controller's
        torque limits; ``minv_jt`` (6, nv), M⁻¹ [J_p; J_r]ᵀ row by row, is solved here with
        numpy when not given (the env binds MuJoCo's), and M q̇ is M @ qd."""
        if minv_jt is None:
            minv_jt = np.linalg.solve(M, np.vstack([jacp, jacr]).T).T.copy()
        return RobotState(
            x_r, R, jacp, jacr, M, gravity, bias, q, qd, self.torque_limits, minv_jt, M @ qd
        )

    def tick(self, robot: RobotState, guides: GuideEval) -> FloatArray:
        """Compute the motor torque for the state given, then advance the phases by dt.

        ``guides`` must be the guide evaluation at the current :attr:`phases`. Returns
        :attr:`torque` (u − g, clipped; the same array every call).
        """
        if self.method.python is not None:
            self._call_python_method(
                robot.x_r, robot.jacp @ robot.qd, guides.means, guides.jac_vm, guides.cov
            )
        kernel.tick(self.params, robot, guides, self.state, self.outputs, self.workspace)
        return self.outputs.tau

    def _call_python_method(
        self, x_r: FloatArray, xd_r: FloatArray, means: FloatArray, jac: FloatArray,
        cov: FloatArray,
    ) -> None:  # fmt: skip
        """Run a Python method on this tick's inputs; store its q and w where the kernel reads."""
        assert self.method.python is not None
        st, n = self.state, self.n_guides
        inputs = MethodInputs(
            x_r, xd_r, means, jac, cov, st.phases.copy(), eq.mahalanobis_sq(x_r, means, cov),
            self.dt, bool(st.mode[ifc.M_FRESH]),
        )  # fmt: skip
        q, w = check_outputs(self.method.name, *self.method.python(inputs), n)
        st.method_state[:n] = q
        st.method_state[n:] = w

    # ---------------------------------------------------------------- results (views)
    @property
    def phases(self) -> FloatArray:
        """The carts' phases s_i, advanced by the last tick (a live array)."""
        return self.state.phases

    @property
    def torque(self) -> FloatArray:
        """Motor torque u − g(q) of the last tick, N·m (a live array)."""
        return self.outputs.tau

    @property
    def q_posture(self) -> FloatArray:
        """Posture q* the spring pulls towards (zero stiffness by default)."""
        return self.state.q_posture

    @property
    def R_des(self) -> FloatArray:
        """Wrist orientation the rotational spring holds."""
        return self.state.R_des

    @property
    def evaluated_phases(self) -> FloatArray:
        """Phases s_i at which the last tick was evaluated (before it advanced them)."""
        return self.outputs.guide[:, ifc.G_PHASE]

    @property
    def phase_velocities(self) -> FloatArray:
        """ṡ_i of eq. (7), with the rail end stops applied."""
        return self.outputs.guide[:, ifc.G_SDOT]

    @property
    def probabilities(self) -> FloatArray:
        """The method's intent estimate q_i (p_i of eq. (21)-(22) for "paper"), whatever the
        mode; it sums to 1."""
        return self.outputs.guide[:, ifc.G_P]

    @property
    def weights(self) -> FloatArray:
        """Weights applied in eq. (10): the method's (multi; p for "paper"), one-hot (single),
        zeros (none), or the tank-limited blend on the way to them. >= 0, any sum."""
        return self.outputs.guide[:, ifc.G_W]

    @property
    def mahalanobis_sq(self) -> FloatArray:
        """ε_iᵀ Σ_i⁻¹ ε_i, the exponent of eq. (22)."""
        return self.outputs.guide[:, ifc.G_MAHA]

    @property
    def guide_dissipation(self) -> FloatArray:
        """Power each mechanism's dampers dissipate, −E_i of eq. (32) before weighting, W."""
        return self.outputs.guide[:, ifc.G_DISS]

    @property
    def guide_forces(self) -> FloatArray:
        """F_vm,i of eq. (9), (N, 3), before weighting."""
        return self.outputs.guide[:, ifc.G_FORCE]

    @property
    def assistance_force(self) -> FloatArray:
        """F_res of eq. (10) with the applied weights: the force the operator feels."""
        return self.outputs.vector[ifc.V_FRES]

    @property
    def removal_force(self) -> FloatArray:
        """A method's force beyond its weighted springs, part of :attr:`assistance_force`,
        N (``escape``'s tangent removal; zeros otherwise)."""
        return self.outputs.vector[ifc.V_REMOVAL]

    @property
    def wrist_velocity(self) -> FloatArray:
        """ẋ_r = J_p q̇ used by the tick."""
        return self.outputs.vector[ifc.V_XDOT]

    @property
    def saturated(self) -> bool:
        """Whether the last torque hit a joint torque limit and was clipped."""
        return bool(self.outputs.vector[ifc.V_SATURATED])

    @property
    def lyapunov(self) -> float:
        """V of eq. (12) with the applied weights, J."""
        return float(self.outputs.energy[ifc.E_LYAPUNOV])

    @property
    def energy(self) -> float:
        """The storage H = V + E_orientation + E_posture, J (without the tank)."""
        return float(self.outputs.energy[ifc.E_STORAGE])

    @property
    def tank_energy(self) -> float:
        """The tank's energy T, J (0 when the tank is off)."""
        return float(self.outputs.energy[ifc.E_TANK])
