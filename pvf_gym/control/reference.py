"""The controller tick in plain numpy, built from the paper's equations: the reference.

:func:`reference_tick` assembles one control step from the functions of
:mod:`~pvf_gym.control.equations` (the paper), :mod:`~pvf_gym.control.redundancy` and
:mod:`~pvf_gym.control.tank`, in the order the compiled tick runs them. It takes and fills
the same tuples as :func:`pvf_gym.control.kernel.tick`, which is held equal to it by
``tests/test_control.py``; the stability analysis uses its pieces to recompute energies.
It is about 50 times slower than the kernel and is never on the env's hot path.
"""

from __future__ import annotations

import numpy as np

from pvf_gym.assist.reference import reference_removal, reference_weigh
from pvf_gym.control import equations as eq
from pvf_gym.control import interface as ifc
from pvf_gym.control import redundancy as red
from pvf_gym.control import tank
from pvf_gym.control.interface import (
    ControllerState,
    FloatArray,
    GuideEval,
    RobotState,
    TickOutputs,
    TickParams,
)


def target_weights(mode: int, active: int, w_method: FloatArray) -> FloatArray:
    """The weights each assistance mode asks for: the method's (multi), one-hot on the
    intended guide (single), zeros (none)."""
    if mode == ifc.MODE_MULTI:
        return w_method.copy()
    if mode == ifc.MODE_SINGLE:
        return np.eye(len(w_method))[active]
    return np.zeros(len(w_method))


def clip_torque(
    tau: FloatArray, gravity: FloatArray, limits: FloatArray
) -> tuple[FloatArray, bool]:
    """Clip the motor torque so that it and g + it stay within ±limits; and whether it did.

    The actuators add g(q) to the motor torque and clamp the sum to the joint's limit, so the
    motor torque is kept where neither clamp cuts it: the reported torque is the applied one.
    """
    lo = np.maximum(-limits - gravity, -limits)
    hi = np.minimum(limits - gravity, limits)
    clipped = np.minimum(np.maximum(tau, lo), hi)
    return clipped, bool(np.any(clipped != tau))


def reference_tick(
    params: TickParams,
    robot: RobotState,
    guides: GuideEval,
    state: ControllerState,
    out: TickOutputs,
) -> None:
    """One control step: fill ``out`` and advance ``state`` (phases, weights, tank, fresh)."""
    p_ = params
    x_r, qd = robot.x_r, robot.qd
    means, J_vm, cov = guides.means, guides.jac_vm, guides.cov
    s = state.phases.copy()
    xd_r = robot.jacp @ qd
    omega = robot.jacr @ qd

    # Eq. (7)-(9) per guide, the dampers' dissipation (eq. 32) and the phase step.
    b_vm = eq.singularity_damping(J_vm, p_.b_vm_max, p_.b_vm_gamma)
    s_dot = eq.rail_end_stop(s, eq.phase_velocity(x_r, xd_r, means, J_vm, p_.k, p_.b, b_vm))
    if p_.frozen_phases:
        s_dot = np.zeros_like(s_dot)
    xd_vm = eq.cart_velocity(J_vm, s_dot)
    F_vm = eq.guide_force(x_r, xd_r, means, xd_vm, p_.k, p_.b)
    diss = eq.guide_dissipation(xd_vm - xd_r[None, :], s_dot, p_.b, b_vm)
    state.phases[:] = eq.advance_phase(s, s_dot, p_.dt)

    # The method's intent estimate and weights (pvf_gym.assist), the mode's weights, and the
    # tank's share of the weight change.
    eps = means - x_r[None, :]
    eps_sq = np.einsum("ij,ij->i", eps, eps)
    maha = eq.mahalanobis_sq(x_r, means, cov)
    fresh = bool(state.mode[ifc.M_FRESH])
    method = int(state.mode[ifc.M_METHOD])
    mode = int(state.mode[ifc.M_MODE])
    p, w_method = reference_weigh(
        method, state.method_params, state.method_state, fresh, p_.dt, maha, eps_sq, s, xd_r,
        x_r, robot.f_h, s_dot, J_vm,
    )  # fmt: skip
    target = target_weights(mode, int(state.mode[ifc.M_ACTIVE]), w_method)
    d_phi = 0.0
    if fresh or not p_.energy_tank:
        w = target
    else:
        w, d_phi = tank.tank_weights(
            target, state.weights, eps_sq, p_.k, float(state.tank[0]), p_.tank_min, p_.tank_max
        )
        state.tank[0] -= d_phi
    state.weights[:] = w
    state.mode[ifc.M_FRESH] = 0
    F_res = eq.resultant_force(w, F_vm)
    # A method's force without a potential (escape's tangent removal), paid from the tank.
    F_rem = np.zeros(3)
    removal = 0.0
    if mode == ifc.MODE_MULTI:
        F_rem = reference_removal(method, state.method_state, w, F_vm, J_vm)
        power = float(F_rem @ xd_r)
        if p_.energy_tank and not fresh:
            gamma = tank.removal_scale(power, p_.dt, float(state.tank[0]), p_.tank_min, p_.tank_max)
            F_rem = gamma * F_rem
            power *= gamma
            state.tank[0] -= p_.dt * power
        removal = p_.dt * power
        F_res = F_res + F_rem

    # Redundancy terms with their potentials, then the torque of Section V.C.
    J6 = np.vstack([robot.jacp, robot.jacr])
    u = eq.guide_torque(robot.gravity, robot.jacp, F_res)
    u += red.orientation_torque(
        robot.jacr, robot.R, state.R_des, omega, p_.orientation_stiffness, p_.orientation_damping
    )
    u += red.posture_torque(
        J6, robot.M, robot.q, qd, state.q_posture, p_.posture_stiffness, p_.posture_damping
    )
    u += red.wrist_damping_torque(robot.jacp, qd, p_.wrist_damping)
    if p_.coriolis_compensation:
        u += robot.bias - robot.gravity
    # The actuators add g(q) themselves (MuJoCo's gravcomp), so the motors get u − g.
    tau, saturated = clip_torque(u - robot.gravity, robot.gravity, robot.torque_limits)
    dissipated = float(w @ diss) + red.redundancy_dissipation(
        J6, robot.M, qd, omega, p_.orientation_damping, p_.posture_damping, p_.wrist_damping
    )
    if p_.energy_tank and not fresh:
        state.tank[0] = tank.tank_fill(float(state.tank[0]), dissipated, p_.dt, p_.tank_max)

    V = eq.lyapunov(qd, robot.M, eps, w, p_.k)
    E_ori = red.orientation_energy(robot.R, state.R_des, p_.orientation_stiffness)
    E_post = red.posture_energy(robot.q, state.q_posture, p_.posture_stiffness)

    out.tau[:] = tau
    out.guide[:, ifc.G_PHASE] = s
    out.guide[:, ifc.G_SDOT] = s_dot
    out.guide[:, ifc.G_P] = p
    out.guide[:, ifc.G_W] = w
    out.guide[:, ifc.G_MAHA] = maha
    out.guide[:, ifc.G_DISS] = diss
    out.guide[:, ifc.G_FORCE] = F_vm
    out.guide[:, ifc.G_EPS_SQ] = eps_sq
    out.vector[ifc.V_FRES] = F_res
    out.vector[ifc.V_XDOT] = xd_r
    out.vector[ifc.V_SATURATED] = 1.0 if saturated else 0.0
    out.vector[ifc.V_OMEGA] = omega
    out.vector[ifc.V_REMOVAL] = F_rem
    out.energy[ifc.E_LYAPUNOV] = V
    out.energy[ifc.E_STORAGE] = V + E_ori + E_post
    out.energy[ifc.E_TANK] = float(state.tank[0])
    out.energy[ifc.E_ORIENTATION] = E_ori
    out.energy[ifc.E_POSTURE] = E_post
    out.energy[ifc.E_DISSIPATION] = dissipated
    out.energy[ifc.E_WEIGHTS] = d_phi
    out.energy[ifc.E_KINETIC] = 0.5 * float(qd @ robot.M @ qd)
    out.energy[ifc.E_REMOVAL] = removal
