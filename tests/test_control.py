"""The controller's equations against hand computations, and the compiled tick against the reference."""

from __future__ import annotations

import numpy as np
import pytest

from pvf_gym.control import ControllerGains, ParallelGuideController, TankConfig, kernel, tank
from pvf_gym.control import equations as eq
from pvf_gym.control import interface as ifc
from pvf_gym.control import redundancy as red
from pvf_gym.control.reference import reference_tick

K, B = 700.0, 50.0


def test_phase_velocity_matches_hand_computation() -> None:
    # Rail along x with speed 2 m per unit phase; wrist 1 cm ahead of the cart, at rest.
    x_r = np.array([0.01, 0.0, 0.0])
    xd_r = np.zeros(3)
    x_vm = np.zeros((1, 3))
    J_vm = np.array([[2.0, 0.0, 0.0]])
    # eq. (7): (J b J + b_vm)^-1 J k (x_r - x_vm) = 2*700*0.01 / (50*4 + 0) = 0.07
    s_dot = eq.phase_velocity(x_r, xd_r, x_vm, J_vm, K, B, np.zeros(1))
    assert s_dot == pytest.approx([0.07], rel=1e-12)
    # A wrist moving along the rail at 0.2 m/s drags the cart: + 2*50*0.2/200 = 0.1.
    s_dot = eq.phase_velocity(x_r, np.array([0.2, 0, 0]), x_vm, J_vm, K, B, np.zeros(1))
    assert s_dot == pytest.approx([0.17], rel=1e-12)
    # Motion perpendicular to the rail does not move the cart.
    s_dot = eq.phase_velocity(np.zeros(3), np.array([0, 0.3, 0]), x_vm, J_vm, K, B, np.zeros(1))
    assert s_dot == pytest.approx([0.0], abs=1e-15)


def test_singularity_damping_limits() -> None:
    J = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b_vm = eq.singularity_damping(J, b_vm_max=5.0, gamma=0.01)
    # det = 0 -> B_max; det = 0.01 -> B_max e^-4; det = 1 -> e^-400 ~ 0
    assert b_vm == pytest.approx([5.0, 5.0 * np.exp(-4.0), 0.0], abs=1e-12)
    # With a stalled rail, eq. (7) stays finite thanks to b_vm.
    s_dot = eq.phase_velocity(np.ones(3), np.zeros(3), np.zeros((1, 3)), J[:1], K, B, b_vm[:1])
    assert np.isfinite(s_dot).all() and s_dot[0] == 0.0


def test_guide_force_is_spring_plus_damper() -> None:
    x_r = np.array([0.0, 0.0, 0.0])
    xd_r = np.array([0.1, 0.0, 0.0])
    x_vm = np.array([[0.0, 0.02, 0.0]])
    xd_vm = np.array([[0.1, 0.0, 0.0]])
    # 700 * 0.02 in y; the damper sees no relative velocity.
    assert eq.guide_force(x_r, xd_r, x_vm, xd_vm, K, B) == pytest.approx(
        np.array([[0.0, 14.0, 0.0]])
    )
    xd_vm = np.zeros((1, 3))
    assert eq.guide_force(x_r, xd_r, x_vm, xd_vm, K, B) == pytest.approx(
        np.array([[-5.0, 14.0, 0.0]])
    )


def test_probabilities_hand_computed_and_far_guides_safe() -> None:
    x_r = np.zeros(3)
    cov = np.stack([np.eye(3) * 0.01, np.eye(3) * 0.04])
    x_vm = np.array([[0.1, 0, 0], [0.0, 0.2, 0]])
    # d1^2 = 0.01/0.01 = 1, d2^2 = 0.04/0.04 = 1 -> equal.
    assert eq.guide_probabilities(x_r, x_vm, cov) == pytest.approx([0.5, 0.5])
    x_vm = np.array([[0.1, 0, 0], [0.0, 0.4, 0]])  # d2^2 = 4
    g1, g2 = np.exp(-0.5), np.exp(-2.0)
    assert eq.guide_probabilities(x_r, x_vm, cov) == pytest.approx([g1 / (g1 + g2), g2 / (g1 + g2)])
    # 100 m away in 1 cm tubes: exp underflows for both, the softmax does not.
    x_vm = np.array([[100.0, 0, 0], [100.1, 0, 0]])
    p = eq.guide_probabilities(x_r, x_vm, np.stack([np.eye(3) * 1e-4] * 2))
    assert np.isfinite(p).all() and p == pytest.approx([1.0, 0.0])


def test_resultant_force_and_lyapunov() -> None:
    F = np.array([[1.0, 2.0, 3.0], [10.0, 0.0, 0.0]])
    assert eq.resultant_force(np.array([0.25, 0.75]), F) == pytest.approx([7.75, 0.5, 0.75])
    M = np.diag([2.0, 3.0])
    qd = np.array([1.0, 2.0])
    eps = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]])
    # 0.5*(2 + 12) + 0.5*700*(0.25*0.01 + 0.75*0.04) = 7 + 11.375
    assert eq.lyapunov(qd, M, eps, np.array([0.25, 0.75]), K) == pytest.approx(18.375)


def test_rail_end_stop() -> None:
    s = np.array([0.0, 0.0, 1.0, 1.0, 0.5])
    sd = np.array([-1.0, 1.0, 1.0, -1.0, -2.0])
    assert eq.rail_end_stop(s, sd) == pytest.approx([0.0, 1.0, 0.0, -1.0, -2.0])
    assert eq.advance_phase(
        np.array([0.999, 0.001]), np.array([1.0, -1.0]), 0.002
    ) == pytest.approx([1.0, 0.0])


def test_guide_dissipation_is_minus_E_of_eq_32() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        x_r, xd_r = rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.3
        x_vm, J_vm = rng.normal(size=(1, 3)) * 0.05, rng.normal(size=(1, 3))
        s_dot = eq.phase_velocity(x_r, xd_r, x_vm, J_vm, K, B, np.zeros(1))
        eps_dot = eq.cart_velocity(J_vm, s_dot) - xd_r
        diss = eq.guide_dissipation(eps_dot, s_dot, B, np.zeros(1))
        # Eq. (32) for one guide with p = 1: E = -k² εᵀAε - b ẋᵀ(I - bA)ẋ, A = J(JᵀbJ)⁻¹Jᵀ.
        eps = (x_vm - x_r)[0]
        A = np.outer(J_vm[0], J_vm[0]) / (B * J_vm[0] @ J_vm[0])
        E = -(K**2) * eps @ A @ eps - B * xd_r @ (np.eye(3) - B * A) @ xd_r
        assert diss[0] == pytest.approx(-E, rel=1e-10)
        assert diss[0] >= 0.0


def _random_arm(rng: np.random.Generator, nv: int = 7) -> tuple[np.ndarray, np.ndarray]:
    A = rng.normal(size=(nv, nv))
    M = A @ A.T + nv * np.eye(nv)
    J = rng.normal(size=(6, nv))
    return M, J


def _rot(axis: np.ndarray, theta: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K_ = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(theta) * K_ + (1 - np.cos(theta)) * K_ @ K_


def test_orientation_spring_has_an_exact_potential() -> None:
    rng = np.random.default_rng(0)
    R_des = _rot(rng.normal(size=3), 0.7)
    # Error of a rotation θ about a: sin θ · a, and the energy K (1 - cos θ).
    axis = np.array([0.0, 0.0, 1.0])
    R = R_des @ _rot(axis, -0.2)
    assert red.orientation_error(R, R_des) == pytest.approx(R_des @ axis * np.sin(0.2))
    assert red.orientation_energy(R, R_des, 40.0) == pytest.approx(40.0 * (1 - np.cos(0.2)))
    # Power of the moment K e equals -dE/dt along any rotation ω, far from the target too.
    for theta in (0.05, 1.0, 2.5):
        R = _rot(rng.normal(size=3), theta) @ R_des
        omega, h = rng.normal(size=3), 1e-6
        dE = red.orientation_energy(_rot(omega, h * np.linalg.norm(omega)) @ R, R_des, 40.0)
        dE -= red.orientation_energy(_rot(omega, -h * np.linalg.norm(omega)) @ R, R_des, 40.0)
        power = omega @ (40.0 * red.orientation_error(R, R_des))
        assert dE / (2 * h) == pytest.approx(-power, rel=1e-6)


def test_self_motion_damper_is_passive_and_invisible_at_the_wrist() -> None:
    rng = np.random.default_rng(1)
    M, J = _random_arm(rng)
    q, qd, q0 = rng.normal(size=7), rng.normal(size=7), rng.normal(size=7)
    tau = red.posture_torque(J, M, q, qd, q0, 0.0, 4.0)
    assert np.linalg.norm(tau) > 1e-3
    unprojected = J @ np.linalg.solve(M, 4.0 * M @ qd)
    assert np.linalg.norm(J @ np.linalg.solve(M, tau)) < 1e-4 * np.linalg.norm(unprojected)
    # Power: −D_q (q̇ᵀMq̇ − (Jq̇)ᵀΛ(Jq̇)), twice the self-motion's kinetic energy
    # ½ (N q̇)ᵀ M (N q̇) (up to Λ's 1e-6 regularisation, which only lowers the second term).
    N = red.null_space_projector(J, M)
    lam = red.task_inertia(J, M)
    power = -4.0 * (qd @ M @ qd - (J @ qd) @ lam @ (J @ qd))
    assert qd @ tau == pytest.approx(power, rel=1e-10) and qd @ tau < 0
    assert qd @ tau == pytest.approx(-4.0 * (N @ qd) @ M @ (N @ qd), rel=1e-4)
    # The spring part is the exact gradient of the posture energy.
    tau_k = red.posture_torque(J, M, q, np.zeros(7), q0, 20.0, 4.0)
    dq, h = rng.normal(size=7), 1e-6
    dE = red.posture_energy(q + h * dq, q0, 20.0) - red.posture_energy(q - h * dq, q0, 20.0)
    assert dE / (2 * h) == pytest.approx(-(dq @ tau_k), rel=1e-8)
    # The wrist damper: power -b_w ‖ẋ_r‖², and no moment.
    tau_w = red.wrist_damping_torque(J[:3], qd, 20.0)
    assert qd @ tau_w == pytest.approx(-20.0 * (J[:3] @ qd) @ (J[:3] @ qd))


def test_tank_pays_for_weight_changes_and_keeps_its_floor() -> None:
    eps_sq = np.array([0.01, 0.0004])  # 10 cm and 2 cm from the two carts
    w_old = np.array([0.0, 1.0])
    # Moving weight to the far guide costs ½·700·(0.01 − 0.0004) = 3.36 J.
    full = tank.weight_change_energy(np.array([1.0, 0.0]), w_old, eps_sq, K)
    assert full == pytest.approx(3.36)
    w, cost = tank.tank_weights(np.array([1.0, 0.0]), w_old, eps_sq, K, 10.0, 0.05, 10.0)
    assert w == pytest.approx([1.0, 0.0]) and cost == pytest.approx(3.36)
    # A tank holding 1 J above its floor pays for that much of the change and no more.
    w, cost = tank.tank_weights(np.array([1.0, 0.0]), w_old, eps_sq, K, 1.05, 0.05, 10.0)
    assert cost == pytest.approx(1.0) and w == pytest.approx([1.0 / 3.36, 1 - 1.0 / 3.36])
    assert w.sum() == pytest.approx(1.0)
    # Empty: the weights stay; the ramp goes smoothly to 0 at the floor.
    w, cost = tank.tank_weights(np.array([1.0, 0.0]), w_old, eps_sq, K, 0.05, 0.05, 10.0)
    assert cost == 0.0 and w == pytest.approx(w_old)
    assert tank.tank_ramp(0.05, 0.05, 2.05) == 0.0 and tank.tank_ramp(0.25, 0.05, 2.05) == 1.0
    assert tank.tank_ramp(0.15, 0.05, 2.05) == pytest.approx(0.5)
    # A change towards the nearer guide returns energy; the cap discards what exceeds it.
    w, cost = tank.tank_weights(
        np.array([0.0, 1.0]), np.array([1.0, 0.0]), eps_sq, K, 0.05, 0.05, 1.0
    )
    assert cost == pytest.approx(-3.36) and w == pytest.approx([0.0, 1.0])
    assert tank.tank_fill(0.9, 100.0, 0.002, 1.0) == 1.0
    assert tank.tank_fill(0.5, 10.0, 0.002, 1.0) == pytest.approx(0.52)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"minimum": -1.0}, "tank_min=-1.0"),
        ({"maximum": float("inf")}, "tank_max=inf"),
        ({"initial": float("nan")}, "tank_initial=nan"),
        ({"minimum": 2.0, "maximum": 1.0}, "tank_min=2.0 must be below tank_max=1.0"),
        ({"initial": 5.0}, "tank_initial=5.0 must lie in"),
    ],
)
def test_bad_tank_bounds_are_rejected(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TankConfig(enabled=True, **kwargs)


# --------------------------------------------------------------- kernel == reference
def _case(rng: np.random.Generator, n: int, **over: object) -> dict:
    """A random but valid tick input; ``over`` replaces entries."""
    M, J = _random_arm(rng)
    A = rng.normal(size=(n, 3, 3))
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q2, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = rng.uniform(0, 1, size=n)
    s[0] = 1.0  # exercise the end stop
    case = {
        "x_r": rng.normal(size=3) * 0.1, "R": Q, "R_des": Q2, "jacp": J[:3].copy(),
        "jacr": J[3:].copy(), "M": M, "gravity": rng.normal(size=7), "bias": rng.normal(size=7),
        "q": rng.normal(size=7), "qd": rng.normal(size=7) * 0.3, "q0": rng.normal(size=7),
        "means": rng.normal(size=(n, 3)) * 0.1, "jac": rng.normal(size=(n, 3)),
        "cov": A @ A.transpose(0, 2, 1) * 0.001 + np.eye(3) * 1e-4, "s": s,
        "limits": np.full(7, 1e6), "weights": rng.dirichlet(np.ones(n)), "fresh": False,
        "tank": 1.0,
    }  # fmt: skip
    case.update(over)
    return case


def _inputs(case: dict, ctrl: ParallelGuideController) -> tuple:
    ctrl.reset(case["q0"], case["R_des"], phases=case["s"])
    ctrl.state.weights[:] = case["weights"]
    ctrl.state.mode[ifc.M_FRESH] = int(case["fresh"])
    ctrl.state.tank[0] = case["tank"] if ctrl.tank_config.enabled else 0.0
    jac = np.vstack([case["jacp"], case["jacr"]])
    minv_jt = np.linalg.solve(case["M"], jac.T).T.copy()  # what mj_solveM gives the env
    robot = ifc.RobotState(
        case["x_r"], case["R"], case["jacp"], case["jacr"], case["M"], case["gravity"],
        case["bias"], case["q"], case["qd"], np.asarray(case["limits"], float), minv_jt,
        case["M"] @ case["qd"],  # what mj_mulM gives the env
    )  # fmt: skip
    return robot, ifc.GuideEval(case["means"], case["jac"], case["cov"])


def _both(case: dict, mode: str, active: int = 0, **ctrl_kwargs: object) -> tuple:
    """Run the kernel and the reference on the same case; return both (state, outputs)."""
    n = len(case["s"])
    ctrl = ParallelGuideController(n, np.asarray(case["limits"], float), 0.002, mode=mode,
                                   active=active, **ctrl_kwargs)  # fmt: skip
    robot, guides = _inputs(case, ctrl)
    ref_state = ifc.ControllerState(*(a.copy() for a in ctrl.state))
    ref_out = ifc.new_outputs(n, 7)
    reference_tick(ctrl.params, robot, guides, ref_state, ref_out)
    kernel.tick(ctrl.params, robot, guides, ctrl.state, ctrl.outputs, ctrl.workspace)
    return (ctrl.state, ctrl.outputs), (ref_state, ref_out), ctrl


def _assert_equal(fast: tuple, ref: tuple) -> None:
    names = ("phases", "weights", "tank", "mode", "q_posture", "R_des", "method_params",
             "method_state", "tau", "guide", "vector", "energy")  # fmt: skip
    for name, a, b in zip(names, (*fast[0], *fast[1]), (*ref[0], *ref[1]), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)


GAINS = ControllerGains(posture_stiffness=3.0)


@pytest.mark.parametrize("mode", ["none", "single", "multi"])
@pytest.mark.parametrize("n", [1, 2, 8])
def test_kernel_matches_reference_in_every_mode(mode: str, n: int) -> None:
    case = _case(np.random.default_rng(n * 10 + len(mode)), n)
    fast, ref, ctrl = _both(case, mode, active=n - 1, gains=GAINS)
    _assert_equal(fast, ref)
    assert ctrl.energy == pytest.approx(
        ctrl.lyapunov + red.orientation_energy(case["R"], case["R_des"], 40.0)
        + red.posture_energy(case["q"], case["q0"], 3.0), rel=1e-12,
    )  # fmt: skip


def test_kernel_matches_reference_on_a_stalled_rail() -> None:
    # ‖J_vm‖² = 1e-6 m² ≪ γ = 0.01 m²: the cart's motion is set by b_vm of eq. (8).
    case = _case(np.random.default_rng(7), 2, jac=np.array([[1e-3, 0, 0], [0, 1e-3, 0]]))
    case["s"] = np.array([0.5, 0.5])
    fast, ref, ctrl = _both(case, "multi")
    _assert_equal(fast, ref)
    b_vm = eq.singularity_damping(case["jac"], 5.0, 0.01)
    assert b_vm == pytest.approx(5.0 * np.exp(-4e-4), rel=1e-12)
    assert np.all(np.abs(ctrl.phase_velocities) > 0) and np.all(np.abs(ctrl.phase_velocities) < 1)


def test_kernel_matches_reference_with_frozen_phases_and_coriolis() -> None:
    case = _case(np.random.default_rng(8), 3)
    fast, ref, ctrl = _both(case, "multi", frozen_phases=True, coriolis_compensation=True)
    _assert_equal(fast, ref)
    assert np.all(ctrl.phase_velocities == 0.0) and np.array_equal(ctrl.phases, case["s"])


def test_kernel_matches_reference_under_torque_saturation() -> None:
    limits = np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0])
    case = _case(np.random.default_rng(5), 2, limits=limits,
                 gravity=np.array([300.0, -300.0, 0, 0, 0, 0, 0]),
                 qd=np.array([-30.0, 30.0, 0, 0, 0, 0, 0]))  # fmt: skip
    fast, ref, ctrl = _both(case, "multi")
    _assert_equal(fast, ref)
    assert ctrl.saturated
    total = ctrl.torque + case["gravity"]
    assert np.all(np.abs(total) <= limits + 1e-9) and np.all(np.abs(ctrl.torque) <= limits)
    assert total[0] == pytest.approx(320.0) and total[1] == pytest.approx(-320.0)


@pytest.mark.parametrize(("level", "expect"), [(2.0, "full"), (0.3, "emptying"), (0.05, "empty")])
def test_kernel_matches_reference_with_the_tank(level: float, expect: str) -> None:
    # The wrist sits on cart 0 and 10 cm from cart 1, whose weight would jump up.
    case = _case(np.random.default_rng(11), 2, tank=level, qd=np.zeros(7),
                 weights=np.array([1.0, 0.0]))  # fmt: skip
    case["means"] = np.stack([case["x_r"], case["x_r"] + [0.1, 0.0, 0.0]])
    case["cov"] = np.stack([np.eye(3) * 1e-2, np.eye(3) * 1.0])
    fast, ref, ctrl = _both(case, "multi", tank=TankConfig(True, 0.05, 2.0, 1.0))
    _assert_equal(fast, ref)
    p, w = ctrl.probabilities, ctrl.weights
    cost = ctrl.outputs.energy[ifc.E_WEIGHTS]
    assert w.sum() == pytest.approx(1.0)
    if expect == "full":
        np.testing.assert_allclose(w, p, rtol=1e-12)
        assert cost == pytest.approx(0.5 * K * p[1] * 0.01)
    elif expect == "emptying":
        # ΔΦ of the full change is ½·700·p_1·0.01; the tank can give only 0.25 J of it.
        beta = 0.25 / (0.5 * K * p[1] * 0.01)
        assert w[1] == pytest.approx(beta * p[1], rel=1e-12) and cost == pytest.approx(0.25)
        # Then the dampers refill it (the carts slide, so they dissipate even at rest).
        refill = 0.002 * ctrl.outputs.energy[ifc.E_DISSIPATION]
        assert refill > 0 and ctrl.tank_energy == pytest.approx(0.05 + refill, rel=1e-12)
    else:
        np.testing.assert_array_equal(w, [1.0, 0.0])
        refill = 0.002 * ctrl.outputs.energy[ifc.E_DISSIPATION]
        assert cost == 0.0 and ctrl.tank_energy == pytest.approx(0.05 + refill, rel=1e-12)


def test_first_tick_after_reset_takes_the_weights_without_charging_the_tank() -> None:
    case = _case(np.random.default_rng(12), 2, fresh=True, weights=np.zeros(2))
    fast, ref, ctrl = _both(case, "multi", tank=TankConfig(True, 0.05, 2.0, 1.0))
    _assert_equal(fast, ref)
    np.testing.assert_allclose(ctrl.weights, ctrl.probabilities, rtol=1e-12)
    assert ctrl.outputs.energy[ifc.E_WEIGHTS] == 0.0 and ctrl.state.mode[ifc.M_FRESH] == 0
    assert ctrl.tank_energy == case["tank"]


def test_bad_configuration_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown assistance mode 'both'"):
        ParallelGuideController(2, np.ones(7), 0.002, mode="both")
    with pytest.raises(ValueError, match="active guide 2"):
        ParallelGuideController(2, np.ones(7), 0.002, mode="single", active=2)
    with pytest.raises(ValueError, match="gain k"):
        ControllerGains(k=-1.0)
    with pytest.raises(ValueError, match="gain b="):
        ControllerGains(b=float("nan"))
    with pytest.raises(ValueError, match="gain wrist_damping=-0.5"):
        ControllerGains(wrist_damping=-0.5)
