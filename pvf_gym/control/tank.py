"""An energy tank for the parallel scheme: beyond the paper, after Ferraguti et al. (2013).

Ferraguti, Secchi, Fantuzzi, "A tank-based approach to impedance control with variable
stiffness", ICRA 2013. A tank of energy T = ½ x_t² pays for every action of the controller
that is not passive, and is filled by what the controller's dampers dissipate, so the
robot's storage plus the tank, H + T, can only fall when nobody pushes.

**What is not passive here.** With the weights held fixed, each virtual mechanism is
passive: its springs have a potential and eq. (32) shows its dampers only dissipate, moving
carts included (:func:`~pvf_gym.control.equations.guide_dissipation`). What the paper's
proof leaves to condition (20) is D of eq. (14), ½ k Σ ṗ_i ‖ε_i‖²: the weights change, and
a guide gaining weight while far from the wrist raises the weighted potential of eq. (12)
out of nothing. In discrete time this is exact: when the weights move from w to w' at a
control step, with the errors ε_i of that step, the storage jumps by
ΔΦ = ½ k Σ_i (w'_i − w_i) ‖ε_i‖², and nothing else changes at that instant.

**The rule.** A weight update with ΔΦ ≤ 0 returns ΔΦ to the tank. One with ΔΦ > 0 is paid
from it: the weights move only the fraction β of the way towards the new probabilities,
w' = w + β (p − w), with β ≤ (T − T_min)/ΔΦ so the tank never falls below T_min, and β also
scaled by a smooth ramp as T nears T_min, so the assistance changes smoothly instead of
stopping at a hard edge. With the paper's method w and p both sum to 1, so does w': the
weights stay a probability, as eq. (21) requires; other methods' weights (``pvf_gym.assist``)
need not sum to 1, and the same rule applies to them. An empty tank therefore freezes the
blend of guides the operator feels (the guide forces themselves keep acting) until damping
refills it.

**Forces without a potential.** A method may add a force F to the wrist that is not the
gradient of any storage (``escape``'s tangent removal). Over the coming step of length h it
does the work h ẋ_rᵀ F on the arm; the tank pays it (Ferraguti's P = F_npᵀ ẋ), F scaled by
γ = min(1, ramp, (T − T_min)/(h ẋ_rᵀ F)) when that work is positive, and takes back
negative work, so H + T still cannot rise. The
tank is bounded above by T_max: dissipation beyond it is not stored (σ = 0 in Ferraguti's
terms), which keeps the energy the tank can ever release bounded.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

RAMP_FRACTION = 0.1
"""The ramp covers the lowest 10 % of [T_min, T_max]: β is scaled to 0 smoothly there."""


def weight_change_energy(
    w_new: FloatArray, w_old: FloatArray, eps_sq: FloatArray, k: float
) -> float:
    """ΔΦ = ½ k Σ_i (w'_i − w_i) ‖ε_i‖², J: the jump of the weighted potential of eq. (12)."""
    return 0.5 * k * float((w_new - w_old) @ eps_sq)


def tank_ramp(T: float, T_min: float, T_max: float) -> float:
    """Smooth factor in [0, 1]: 0 at T_min, 1 from T_min + RAMP_FRACTION (T_max − T_min) up.

    The cubic smoothstep 3u² − 2u³ has zero slope at both ends of the ramp.
    """
    u = (T - T_min) / (RAMP_FRACTION * (T_max - T_min))
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def tank_weights(
    target: FloatArray,
    w_old: FloatArray,
    eps_sq: FloatArray,
    k: float,
    T: float,
    T_min: float,
    T_max: float,
) -> tuple[FloatArray, float]:
    """The applied weights after one update paid from the tank, and what they cost (J).

    Returns (w', ΔΦ); the caller subtracts ΔΦ from T (a negative ΔΦ fills the tank).
    """
    full = weight_change_energy(target, w_old, eps_sq, k)
    if full <= 0.0:
        return target.copy(), full
    beta = min(1.0, tank_ramp(T, T_min, T_max), max(T - T_min, 0.0) / full)
    w_new = w_old + beta * (target - w_old)
    return w_new, beta * full


def removal_scale(power: float, dt: float, T: float, T_min: float, T_max: float) -> float:
    """γ in [0, 1]: the share of a force of power ``power`` (W) the tank can pay for over dt.

    1 for a force that takes energy out (power ≤ 0); else limited by the ramp and by what the
    tank holds above its floor, as :func:`tank_weights` limits β.
    """
    if power <= 0.0:
        return 1.0
    return min(1.0, tank_ramp(T, T_min, T_max), max(T - T_min, 0.0) / (dt * power))


def tank_fill(T: float, dissipated_power: float, dt: float, T_max: float) -> float:
    """T after one step: plus the dampers' dissipated energy (never negative), capped at T_max."""
    return min(T + dt * max(dissipated_power, 0.0), T_max)


def check_tank_bounds(T_min: float, T_max: float, T_initial: float) -> None:
    """Raise ValueError naming the value unless 0 ≤ T_min < T_initial ≤ T_max, all finite."""
    for name, value in (("tank_min", T_min), ("tank_max", T_max), ("tank_initial", T_initial)):
        if not np.isfinite(value) or value < 0.0:
            raise ValueError(f"{name}={value!r} must be a finite energy >= 0 J")
    if not T_min < T_max:
        raise ValueError(f"tank_min={T_min!r} must be below tank_max={T_max!r}")
    if not T_min < T_initial <= T_max:
        raise ValueError(
            f"tank_initial={T_initial!r} must lie in (tank_min, tank_max] = ({T_min!r}, {T_max!r}]"
        )
