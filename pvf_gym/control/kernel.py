"""The fused, compiled controller tick: the reference tick of :mod:`~pvf_gym.control.reference` in one pass.

The tick runs at every physics step (500 Hz), so its cost decides the env's speed. The numpy
reference costs about 100 µs per tick in small-array overhead; this numba kernel does the
same arithmetic in a few µs by looping over guides in compiled code, using closed-form 3×3
inverses, M⁻¹ Jᵀ and M q̇ from MuJoCo's own sparse M and its factorisation (so the dense M
is never needed: ``RobotState.m_qd``), an in-place Cholesky factorisation
for the 6×6 task-space solve, and writing only
into arrays the caller preallocated. It takes the named tuples of :mod:`.interface`.
``error_model="numpy"`` makes a degenerate input give inf/NaN (which the env reports as a
physics error) instead of raising mid-step. ``tests/test_control.py`` holds it equal to
:func:`pvf_gym.control.reference.reference_tick` to 1e-12, on cases that exercise every term.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pvf_gym.assist.compiled import has_removal, removal_into, weigh
from pvf_gym.control import interface as ifc
from pvf_gym.control.interface import (
    ControllerState,
    GuideEval,
    RobotState,
    TickOutputs,
    TickParams,
)
from pvf_gym.control.redundancy import TASK_INERTIA_REG
from pvf_gym.control.tank import RAMP_FRACTION


@njit(cache=True, error_model="numpy")
def _cholesky(A: np.ndarray, L: np.ndarray) -> None:
    """Lower Cholesky factor of the SPD matrix A into L (A = L Lᵀ)."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for m in range(j):
                acc -= L[i, m] * L[j, m]
            if i == j:
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
        for j in range(i + 1, n):
            L[i, j] = 0.0


@njit(cache=True, error_model="numpy")
def _chol_solve(L: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> None:
    """Solve L Lᵀ out = rhs for a vector, by forward then backward substitution."""
    n = L.shape[0]
    for i in range(n):
        acc = rhs[i]
        for m in range(i):
            acc -= L[i, m] * out[m]
        out[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = out[i]
        for m in range(i + 1, n):
            acc -= L[m, i] * out[m]
        out[i] = acc / L[i, i]


@njit(cache=True, error_model="numpy")
def tick(
    params: TickParams,
    robot: RobotState,
    guides: GuideEval,
    state: ControllerState,
    out: TickOutputs,
    work: np.ndarray,
) -> None:
    """One control step: fill ``out`` and advance ``state``, as ``reference_tick`` does.

    ``work`` is scratch memory of shape (nv + 6, 16 + nv) (``interface.new_workspace``).
    """
    qd = robot.qd
    nv = qd.shape[0]
    n = state.phases.shape[0]
    k = params.k
    b = params.b
    x_r = robot.x_r
    jacp = robot.jacp
    jacr = robot.jacr
    means = guides.means
    jac_vm = guides.jac_vm
    cov = guides.cov
    og = out.guide

    xd = out.vector[ifc.V_XDOT0 : ifc.V_XDOT0 + 3]
    om = out.vector[ifc.V_OMEGA0 : ifc.V_OMEGA0 + 3]
    f_res = out.vector[ifc.V_FRES0 : ifc.V_FRES0 + 3]
    for r in range(3):
        f_res[r] = 0.0
        acc_p = 0.0
        acc_r = 0.0
        for c in range(nv):
            acc_p += jacp[r, c] * qd[c]
            acc_r += jacr[r, c] * qd[c]
        xd[r] = acc_p
        om[r] = acc_r

    # Eq. (7)-(9), eq. (32)'s dissipation and the exponent of eq. (22), guide by guide.
    for i in range(n):
        e0 = means[i, 0] - x_r[0]
        e1 = means[i, 1] - x_r[1]
        e2 = means[i, 2] - x_r[2]
        a, bb, c_ = cov[i, 0, 0], cov[i, 0, 1], cov[i, 0, 2]
        d, e, f = cov[i, 1, 1], cov[i, 1, 2], cov[i, 2, 2]
        c00 = d * f - e * e
        c01 = c_ * e - bb * f
        c02 = bb * e - c_ * d
        c11 = a * f - c_ * c_
        c12 = bb * c_ - a * e
        c22 = a * d - bb * bb
        det = a * c00 + bb * c01 + c_ * c02
        maha = (
            c00 * e0 * e0
            + c11 * e1 * e1
            + c22 * e2 * e2
            + 2.0 * (c01 * e0 * e1 + c02 * e0 * e2 + c12 * e1 * e2)
        ) / det

        j0, j1, j2 = jac_vm[i, 0], jac_vm[i, 1], jac_vm[i, 2]
        jj = j0 * j0 + j1 * j1 + j2 * j2
        b_vm = params.b_vm_max * np.exp(-4.0 / params.b_vm_gamma * jj)
        num = j0 * (-k * e0 + b * xd[0]) + j1 * (-k * e1 + b * xd[1]) + j2 * (-k * e2 + b * xd[2])
        s_dot = num / (b * jj + b_vm)
        s = state.phases[i]
        if (s <= 0.0 and s_dot < 0.0) or (s >= 1.0 and s_dot > 0.0) or params.frozen_phases:
            s_dot = 0.0
        ed0 = j0 * s_dot - xd[0]
        ed1 = j1 * s_dot - xd[1]
        ed2 = j2 * s_dot - xd[2]
        og[i, ifc.G_PHASE] = s
        og[i, ifc.G_SDOT] = s_dot
        og[i, ifc.G_MAHA] = maha
        og[i, ifc.G_EPS_SQ] = e0 * e0 + e1 * e1 + e2 * e2
        og[i, ifc.G_DISS] = b * (ed0 * ed0 + ed1 * ed1 + ed2 * ed2) + b_vm * s_dot * s_dot
        og[i, ifc.G_F0] = k * e0 + b * ed0
        og[i, ifc.G_F0 + 1] = k * e1 + b * ed1
        og[i, ifc.G_F0 + 2] = k * e2 + b * ed2
        s_new = s + s_dot * params.dt
        state.phases[i] = 0.0 if s_new < 0.0 else (1.0 if s_new > 1.0 else s_new)

    # The assistance method's intent estimate q (ifc.G_P) and the weights it asks for (ifc.G_W)
    # (pvf_gym.assist; "paper" is eq. (21)-(22)), the mode's weights, and ΔΦ of the change.
    mode = state.mode[ifc.M_MODE]
    active = state.mode[ifc.M_ACTIVE]
    method = state.mode[ifc.M_METHOD]
    fresh = state.mode[ifc.M_FRESH] != 0
    weigh(
        method, state.method_params, state.method_state, fresh, params.dt, og[:, ifc.G_MAHA],
        og[:, ifc.G_EPS_SQ], og[:, ifc.G_PHASE], xd, x_r, robot.f_h, og[:, ifc.G_SDOT], jac_vm,
        og[:, ifc.G_P], og[:, ifc.G_W],
    )  # fmt: skip
    charge = params.energy_tank and not fresh
    d_phi = 0.0
    for i in range(n):
        if mode == ifc.MODE_SINGLE:
            og[i, ifc.G_W] = 1.0 if i == active else 0.0
        elif mode != ifc.MODE_MULTI:
            og[i, ifc.G_W] = 0.0
        if charge:
            d_phi += 0.5 * k * (og[i, ifc.G_W] - state.weights[i]) * og[i, ifc.G_EPS_SQ]

    # The tank pays for a weight change that raises the potential (see tank.py).
    if charge:
        if d_phi > 0.0:
            T = state.tank[0]
            u = (T - params.tank_min) / (RAMP_FRACTION * (params.tank_max - params.tank_min))
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
            beta = min(1.0, u * u * (3.0 - 2.0 * u), max(T - params.tank_min, 0.0) / d_phi)
            for i in range(n):
                og[i, ifc.G_W] = state.weights[i] + beta * (og[i, ifc.G_W] - state.weights[i])
            d_phi *= beta
        state.tank[0] -= d_phi
    state.mode[ifc.M_FRESH] = 0

    # Eq. (10), the weighted potential of eq. (12) and the guides' dissipation.
    potential = 0.0
    dissipated = 0.0
    for i in range(n):
        w = og[i, ifc.G_W]
        state.weights[i] = w
        if w != 0.0:
            for r in range(3):
                f_res[r] += w * og[i, ifc.G_F0 + r]
            potential += w * og[i, ifc.G_EPS_SQ]
            dissipated += w * og[i, ifc.G_DISS]

    # A method's force besides its springs (escape's tangent removal) has no potential: the
    # tank pays its power ẋ_rᵀ F over the coming step, or scales it down (see tank.py).
    removal = 0.0
    f_rem = out.vector[ifc.V_REMOVAL0 : ifc.V_REMOVAL0 + 3]
    for r in range(3):
        f_rem[r] = 0.0
    if mode == ifc.MODE_MULTI and has_removal(method):
        removal_into(method, state.method_state, og[:, ifc.G_W], og[:, ifc.G_F0 : ifc.G_F0 + 3], jac_vm, f_rem)
        power = f_rem[0] * xd[0] + f_rem[1] * xd[1] + f_rem[2] * xd[2]
        if charge:
            T = state.tank[0]
            if power > 0.0:
                u = (T - params.tank_min) / (RAMP_FRACTION * (params.tank_max - params.tank_min))
                u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
                gamma = min(
                    1.0, u * u * (3.0 - 2.0 * u), max(T - params.tank_min, 0.0) / (params.dt * power)
                )
                for r in range(3):
                    f_rem[r] *= gamma
                power *= gamma
            state.tank[0] = T - params.dt * power
        for r in range(3):
            f_res[r] += f_rem[r]
        removal = params.dt * power

    mqd = robot.m_qd
    kinetic = 0.0
    for r in range(nv):
        kinetic += qd[r] * mqd[r]
    kinetic *= 0.5
    b_w = params.wrist_damping
    dissipated += b_w * (xd[0] * xd[0] + xd[1] * xd[1] + xd[2] * xd[2])

    # Orientation hold: moment m = K_R e − D_R ω, E = ½ K_R (3 − tr(R_desᵀ R)).
    R = robot.R
    R_des = state.R_des
    m_ = work[nv : nv + 6, 14]
    trace = 0.0
    for t in range(3):
        m_[t] = 0.0
    for c in range(3):
        rx, ry, rz = R[0, c], R[1, c], R[2, c]
        dx, dy, dz = R_des[0, c], R_des[1, c], R_des[2, c]
        m_[0] += 0.5 * (ry * dz - rz * dy)
        m_[1] += 0.5 * (rz * dx - rx * dz)
        m_[2] += 0.5 * (rx * dy - ry * dx)
        trace += rx * dx + ry * dy + rz * dz
    K_R = params.orientation_stiffness
    D_R = params.orientation_damping
    for t in range(3):
        m_[t] = K_R * m_[t] - D_R * om[t]
        dissipated += D_R * om[t] * om[t]
    e_ori = 0.5 * K_R * (3.0 - trace)

    # Self-motion damper −D_q Nᵀ M q̇ = −D_q (M q̇ − Jᵀ Λ J q̇), Λ = (J M⁻¹ Jᵀ)⁻¹. MuJoCo
    # has factorised M already, so robot.minv_jt holds M⁻¹ Jᵀ (a row per row of J) and
    # A = J M⁻¹ Jᵀ is one product; Λ (J q̇) is one 6×6 Cholesky solve with A, and
    # J q̇ = [ẋ_r, ω] is already known.
    X = robot.minv_jt
    ntau = work[:nv, nv + 8]
    A = work[nv : nv + 6, :6]
    L_A = work[nv : nv + 6, 6:12]
    six = work[nv : nv + 6, 12]
    six_sol = work[nv : nv + 6, 13]
    for t in range(6):
        for u_ in range(t + 1):
            acc = 0.0
            if t < 3:
                for r in range(nv):
                    acc += jacp[t, r] * X[u_, r]
            else:
                for r in range(nv):
                    acc += jacr[t - 3, r] * X[u_, r]
            A[t, u_] = acc
            A[u_, t] = acc
        A[t, t] += TASK_INERTIA_REG
    _cholesky(A, L_A)
    for t in range(3):
        six[t] = xd[t]
        six[3 + t] = om[t]
    _chol_solve(L_A, six, six_sol)
    D_q = params.posture_damping
    task_kinetic = 0.0
    for t in range(6):
        task_kinetic += six[t] * six_sol[t]
    dissipated += D_q * (2.0 * kinetic - task_kinetic)
    for r in range(nv):
        acc = mqd[r]
        for t in range(3):
            acc -= jacp[t, r] * six_sol[t] + jacr[t, r] * six_sol[3 + t]
        ntau[r] = D_q * acc

    # u − g: guide force, moment, posture spring and damper (+ C q̇ if asked); then clip so
    # that both the motor torque and g + it stay within the limits.
    K_q = params.posture_stiffness
    e_post = 0.0
    saturated = 0.0
    for r in range(nv):
        dq = state.q_posture[r] - robot.q[r]
        e_post += 0.5 * K_q * dq * dq
        acc = K_q * dq - ntau[r]
        for t in range(3):
            acc += jacp[t, r] * (f_res[t] - b_w * xd[t]) + jacr[t, r] * m_[t]
        if params.coriolis_compensation:
            acc += robot.bias[r] - robot.gravity[r]
        lim = robot.torque_limits[r]
        g = robot.gravity[r]
        lo = max(-lim - g, -lim)
        hi = min(lim - g, lim)
        if acc > hi:
            acc = hi
            saturated = 1.0
        elif acc < lo:
            acc = lo
            saturated = 1.0
        out.tau[r] = acc
    out.vector[ifc.V_SATURATED] = saturated

    if params.energy_tank and not fresh:
        T = state.tank[0] + params.dt * max(dissipated, 0.0)
        state.tank[0] = min(T, params.tank_max)

    lyap = kinetic + 0.5 * k * potential
    en = out.energy
    en[ifc.E_LYAPUNOV] = lyap
    en[ifc.E_STORAGE] = lyap + e_ori + e_post
    en[ifc.E_TANK] = state.tank[0]
    en[ifc.E_ORIENTATION] = e_ori
    en[ifc.E_POSTURE] = e_post
    en[ifc.E_DISSIPATION] = dissipated
    en[ifc.E_WEIGHTS] = d_phi
    en[ifc.E_KINETIC] = kinetic
    en[ifc.E_REMOVAL] = removal
