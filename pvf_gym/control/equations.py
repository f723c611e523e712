"""The paper's equations, one small numpy function each.

This module is the readable reference of the controller of Raiola et al. (ISIC 2015).
Every function cites the equation it implements. The functions are vectorised over the
N guides (leading axis), take plain arrays and return plain arrays, so each can be
checked against a hand computation. The env does not call them at run time: the fused,
compiled tick in :mod:`pvf_gym.control.kernel` does the same arithmetic, and a test
holds the two equal to 1e-12.

Shapes: ``x_r``, ``xd_r`` (3,); per guide ``x_vm``, ``J_vm``, ``eps`` (N, 3);
``cov`` (N, 3, 3); phases and weights (N,). Units are SI: metres, seconds, newtons.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pvf_gym.assist import paper

FloatArray = NDArray[np.float64]


def cart_velocity(J_vm: FloatArray, s_dot: FloatArray) -> FloatArray:
    """Eq. (2): velocity of each cart, ẋ_vm = J_vm(s) ṡ.

    Eq. (1), x_vm = f(s), is the guide's own evaluation (spline or GMR mean); this is
    its chain rule with the phase velocity.
    """
    return J_vm * s_dot[:, None]


def singularity_damping(J_vm: FloatArray, b_vm_max: float, gamma: float) -> FloatArray:
    """Eq. (8): adaptive damping b_vm = B_max exp(-4/γ det(J_vmᵀ J_vm)).

    With a scalar phase, J_vmᵀJ_vm is the 1×1 matrix ‖J_vm‖², so its determinant is the
    squared rail speed. The damping is B_max where the rail stalls (‖J‖ = 0, eq. 7 would
    divide by zero) and vanishes once ‖J‖² is well above γ (units m², like ‖J‖²).
    """
    det = np.einsum("ij,ij->i", J_vm, J_vm)
    return b_vm_max * np.exp(-4.0 / gamma * det)


def phase_velocity(
    x_r: FloatArray,
    xd_r: FloatArray,
    x_vm: FloatArray,
    J_vm: FloatArray,
    k: float,
    b: float,
    b_vm: FloatArray,
) -> FloatArray:
    """Eq. (7): ṡ = (J_vmᵀ b J_vm + b_vm)⁻¹ J_vmᵀ (k (x_r − x_vm) + b ẋ_r).

    This is the ideal, massless cart of eq. (4)-(6): the spring-damper force has no
    component along the rail, so the cart slides to where the wrist pulls it. b_vm of
    eq. (8) keeps the scalar inverse finite where the rail stalls.
    """
    pull = k * (x_r[None, :] - x_vm) + b * xd_r[None, :]
    num = np.einsum("ij,ij->i", J_vm, pull)
    den = b * np.einsum("ij,ij->i", J_vm, J_vm) + b_vm
    return num / den


def rail_end_stop(s: FloatArray, s_dot: FloatArray) -> FloatArray:
    """The ends of the rail stop the cart: ṡ of eq. (7) is zeroed where it would leave [0, 1].

    Without this the clamped cart would still report a velocity J_vm ṡ in eq. (2) and
    the damping term of eq. (9) would pull the wrist along a rail that has ended.
    """
    leaving = ((s <= 0.0) & (s_dot < 0.0)) | ((s >= 1.0) & (s_dot > 0.0))
    return np.where(leaving, 0.0, s_dot)


def advance_phase(s: FloatArray, s_dot: FloatArray, dt: float) -> FloatArray:
    """Integrate eq. (7) over one physics step and keep s on the rail, s ∈ [0, 1].

    Explicit Euler is accurate here because the phase dynamics are first order with time
    constant b/k (0.07 s at the paper's gains), far above the 2 ms step. The clamp is the
    end stop of the rail: at s = 1 the cart rests at the goal.
    """
    return np.clip(s + s_dot * dt, 0.0, 1.0)


def guide_force(
    x_r: FloatArray, xd_r: FloatArray, x_vm: FloatArray, xd_vm: FloatArray, k: float, b: float
) -> FloatArray:
    """Eq. (9): force of each cart on the wrist, F_vm = k(x_vm − x_r) + b(ẋ_vm − ẋ_r)."""
    return k * (x_vm - x_r[None, :]) + b * (xd_vm - xd_r[None, :])


def mahalanobis_sq(x_r: FloatArray, x_vm: FloatArray, cov: FloatArray) -> FloatArray:
    """Squared Mahalanobis distance εᵀΣ⁻¹ε with ε = x_vm − x_r, the exponent of eq. (22)."""
    eps = x_vm - x_r[None, :]
    sol = np.linalg.solve(cov, eps[:, :, None])[:, :, 0]
    return np.einsum("ij,ij->i", eps, sol)


def guide_probabilities(x_r: FloatArray, x_vm: FloatArray, cov: FloatArray) -> FloatArray:
    """Eq. (21)-(22): p_i = g_i / Σ_j g_j with g_i = exp(−½ ε_iᵀ Σ_i⁻¹ ε_i).

    The softmax itself is :func:`pvf_gym.assist.paper.probabilities`, the paper's method's
    one equation: subtracting the smallest distance before exponentiating leaves the ratio of
    eq. (21) unchanged but keeps the largest g at 1, so guides far away give p ≈ 0, not 0/0.
    """
    return paper.probabilities(mahalanobis_sq(x_r, x_vm, cov))


def resultant_force(weights: FloatArray, F_vm: FloatArray) -> FloatArray:
    """Eq. (10): F_res = Σ_i w_i F_vm,i, the weighted sum of guide forces (w = p in the paper)."""
    return weights @ F_vm


def lyapunov(
    qd: FloatArray, M: FloatArray, eps: FloatArray, weights: FloatArray, k: float
) -> float:
    """Eq. (12): V = ½ q̇ᵀ M(q) q̇ + ½ k Σ_i p_i ε_iᵀ ε_i.

    The kinetic energy of the arm plus the weighted potential of the guide springs. M is
    the joint-space inertia including armature (in the env, M q̇ comes from MuJoCo's sparse
    M by ``mj_mulM``).
    """
    kinetic = 0.5 * float(qd @ M @ qd)
    potential = 0.5 * k * float(weights @ np.einsum("ij,ij->i", eps, eps))
    return kinetic + potential


def guide_dissipation(
    eps_dot: FloatArray, s_dot: FloatArray, b: float, b_vm: FloatArray
) -> FloatArray:
    """−E of eq. (32) per guide: the power the two dampers of each virtual mechanism dissipate.

    With the massless cart of eq. (7), the wrist-cart damper of eq. (9) dissipates b‖ε̇_i‖²
    and the phase damper of eq. (8) b_vm,i ṡ_i². Their sum equals
    p_i⁻¹·(−E_i) = k² ε_iᵀA_iε_i + b ẋ_rᵀ(I − bA_i)ẋ_r of eq. (32) (exactly, for b_vm = 0;
    the form here also holds with b_vm > 0 and at the rail's end stops, where ṡ_i = 0), so
    it is never negative: the moving carts do not inject energy. The energy tank is filled
    from it.
    """
    return b * np.einsum("ij,ij->i", eps_dot, eps_dot) + b_vm * s_dot * s_dot


def guide_torque(gravity: FloatArray, J_p: FloatArray, F_res: FloatArray) -> FloatArray:
    """Control law of Section V.C: u = g(q) + J_rᵀ Σ_i p_i (k ε_i + b ε̇_i).

    ``gravity`` is g(q) alone. Compensating the Coriolis/centrifugal torque C q̇ as well
    (all of MuJoCo's ``qfrc_bias``) would leave q̇ᵀ C q̇ = ½ q̇ᵀ Ṁ q̇ in V̇ of eq. (15),
    a term the skew-symmetry of Ṁ − 2C no longer cancels; the env keeps it only behind
    ``coriolis_compensation=True``, for comparison. ``F_res`` is eq. (10), whose terms are
    eq. (9), the same k ε_i + b ε̇_i.
    """
    return gravity + J_p.T @ F_res
