"""Stability evidence for Section V of Raiola et al. (ISIC 2015), measured in the simulator.

The paper proves with the Lyapunov function of eq. (12),
V = ½ q̇ᵀ M q̇ + ½ k Σ p_i ε_iᵀ ε_i, that parallel guides weighted by probabilities are
stable: V̇ = −q̇ᵀ(F + b)q̇ + D for fixed virtual mechanisms (eq. 18), V̇ = −q̇ᵀFq̇ + E + D
with E ≤ 0 for moving ones (eq. 26-35), and D ≤ 0 when condition (20) holds, which the
Gaussian weights of eq. (21)-(22) are argued to satisfy (eq. 23-25, 36-39). This package
runs free-motion trials (zero operator force, "multi" mode) at the 500 Hz control rate
(``frame_skip=1``) and checks each of those statements on every control step.

**The storages.** The env's controller is passive by construction: gravity is compensated
exactly (MuJoCo's gravcomp on the actuators), Coriolis is not compensated, and the terms
beyond the paper's law, the wrist's rotational spring-damper and the posture spring with
its self-motion damper, have potentials. Its storage is

    H = V + E_orientation + E_posture,  E_orientation = ½ K_R (3 − tr(R_desᵀ R)),
    E_posture = ½ K_q ‖q* − q‖²,

(``info["energy"]``), and with the energy tank on, the tank's T (``info["tank_energy"]``)
pays for the weight changes D would otherwise inject. Two candidates are checked, each
plus T (0 without the tank):

* ``paper``: V of eq. (12) exactly as the env reports it (``info["lyapunov"]``), with the
  applied weights. It leaves out the rotational spring's energy, so it can rise while the
  spring hands energy to the arm.
* ``full``: H.

Along any motion with the weights held,

    Ḣ = −q̇ᵀ F q̇ + q̇ᵀ τ + k Σ w_i ε_iᵀ ε̇_i − K_R ωᵀ e − K_q (q* − q)ᵀ q̇

(F = ``dof_damping``, τ = ``controller.torque`` = u − g, which holds the guide force
J_pᵀ F_res, the rotational moment, the posture spring and the dampers; e the orientation
error, ω the wrist's angular velocity), which is minus the dampers' dissipation. What the
weights add is D of eq. (14). In discrete time it is exact: at a control tick the weights
jump from w_n to w_{n+1} with that tick's errors, so H jumps by
D_n h = ½ k Σ (w_{n+1,i} − w_{n,i}) ‖ε_{n+1,i}‖², computed here from the recorded applied
weights (``controller.weights``, which lag the probabilities while the tank pays; the env's
own ``controller.outputs.energy[E_WEIGHTS]`` is checked equal to it). Every rising step is
reported with its D, and counted when D ≤ 0 (``rises_without_positive_D``) or when D does
not account for the whole rise (``rises_beyond_D``, for the storages that carry D, i.e.
without the tank).

**Tolerance for "H rose".** The env integrates with MuJoCo's semi-implicit Euler at
h = 2 ms. On a linear oscillator of angular frequency ω, symplectic Euler conserves a
modified energy H̃ = H − ½ h ω² x v instead of H, so the true energy changes per step by
½ h ω² Δ(x v) ≈ ½ h² ω² (v² − ω² x²), at most h² ω² H, with no physical power at all.
Per trial, the stiffest closed-loop modes at the start state bound ω²:

* guide springs: k λ_max(J_p M⁻¹ J_pᵀ) (≈ 170 s⁻² at the paper's k);
* rotational spring: K_R λ_max(J_r M⁻¹ J_rᵀ), K_R in N·m/rad and J_r M⁻¹ J_rᵀ the wrist's
  inverse rotational inertia (≈ 1100 s⁻², ω ≈ 33 rad/s: the bound's usual maximum);
* posture spring: K_q λ_max(M⁻¹) (0 at the default K_q = 0).

A step counts as a rise beyond tolerance when ΔS_n > (h ω_max)² ``|S_phys,n|`` + 10⁻⁹ J, with
S_phys the candidate without T (the tank is exact bookkeeping, not integrated), i.e. about
0.45 % of H per step. The bound is checked, not assumed: ``integration_residual_ratio`` is
the largest ``|ΔH_n − D_n h − h Ḣ_n|`` / tol_n over contact-free steps, with Ḣ_n the formula
above at state n. A ratio below 1 means the tolerance covers the measured integration
error. The continuous-time D with ṗ of the softmax taken analytically (including the
change of Σ_i(s_i) along the rail) is no substitute for the discrete jump: where the
weights switch within a few steps (narrow learned tubes, Mahalanobis² of several hundred)
h·D_analytic missed D_n h by up to 24 tolerances with fixed and 96 with moving mechanisms
in the 1000-trial runs; ``analytic_D_residual_ratio`` reports it.
Steps in contact with the cupboard or with any other active MuJoCo constraint (joint
limits) are excluded: contact forces are not in model (11).

**The tank's credit.** The tank is filled at tick n with h times the power the dampers
dissipate at state n, the energy the coming step will take out of H, so H_n + T_n holds that
credit one step early; ``earned_tank_violating_steps`` checks H_n + (T before tick n's fill)
as well.

**Condition (20)** is checked in its own terms on two-guide steps whose probabilities are
not saturated (p_1 p_2 > ``P_SATURATED``; below it ṗ of eq. 23, proportional to p_1 p_2, is
under float resolution): it holds when the sign of Δp_1 is that of ‖ε_2‖ − ‖ε_1‖.
**Eq. (25)** (``eq25_agreement``): the sign of Δp_1 against the sign of eq. (23),
p_1 p_2 (ε̇_2ᵀ Σ_2⁻¹ ε_2 − ε̇_1ᵀ Σ_1⁻¹ ε_1), which reduces to ẋ_rᵀ(Σ_1⁻¹ε_1 − Σ_2⁻¹ε_2)
(eq. 24) for frozen phases.

**Start states** lie on the vertical surface through the two guides: the guides are
L-shaped seen from above (through the cupboard opening, then into it), so no flat plane
holds both; the surface through the mean of their horizontal paths, with coordinates u
(arc length along that path, m) and z (m), holds both to within
``GuideSurface.off_surface`` (reported). Starts unreachable by IK or closer than
``clearance`` to the cupboard are redrawn.

Workers pin BLAS threads to one each (``OMP_NUM_THREADS`` and friends are set in the
environment the spawned workers inherit, before they import numpy).

The package: :mod:`.trials` records one free-motion trial (and holds the shared
constants), :mod:`.analysis` turns a trial's trace into the storages' rises with D, the
integration residual, condition (20) and eq. (25) checks and batches them over workers,
:mod:`.report` writes ``stability.json`` and the figures and runs the sweeps.
"""

from pvf_gym.stability.analysis import (
    analyse_trial,
    independent_lyapunov,
    independent_storage,
    make_specs,
    omega_max_sq,
    run_trial,
    run_trials,
    summarize,
)
from pvf_gym.stability.report import (
    REQUIRED_KEYS,
    StabilityRun,
    load_results,
    plot_basin,
    plot_lyapunov,
    plot_sweeps,
    run_stability,
    write_json_atomic,
)
from pvf_gym.stability.trials import (
    CANDIDATES,
    CONVERGED_P,
    DEFAULT_B_SWEEP,
    FORMAT_VERSION,
    GuideSurface,
    ModelConstants,
    Trace,
    TrialConfig,
    TrialSpec,
    guide_surface,
    record_trial,
)

__all__ = [
    "CANDIDATES",
    "CONVERGED_P",
    "DEFAULT_B_SWEEP",
    "FORMAT_VERSION",
    "REQUIRED_KEYS",
    "GuideSurface",
    "ModelConstants",
    "StabilityRun",
    "Trace",
    "TrialConfig",
    "TrialSpec",
    "analyse_trial",
    "guide_surface",
    "independent_lyapunov",
    "independent_storage",
    "load_results",
    "make_specs",
    "omega_max_sq",
    "plot_basin",
    "plot_lyapunov",
    "plot_sweeps",
    "record_trial",
    "run_stability",
    "run_trial",
    "run_trials",
    "summarize",
    "write_json_atomic",
]
