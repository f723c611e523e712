"""The assistance methods: each against its equations by hand, compiled == numpy reference,
the controller tick of every method against the reference tick, and the registry's errors."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pvf_gym import assist
from pvf_gym.assist import blend, compiled, confidence, escape, hard, paper
from pvf_gym.assist.base import BLEND, CONFIDENCE, ESCAPE, HARD, PAPER
from pvf_gym.assist.reference import reference_weigh
from pvf_gym.control import ParallelGuideController, TankConfig, kernel
from pvf_gym.control import interface as ifc
from pvf_gym.control.reference import reference_tick

DT = 0.002
METHODS = ("paper", "hard", "escape", "blend", "confidence")


def _maha_for(p: list[float]) -> np.ndarray:
    """Mahalanobis² that give the paper's probabilities p (maha = −2 log p)."""
    return -2.0 * np.log(np.asarray(p))


# --------------------------------------------------------------- by hand
def test_paper_is_the_softmax_of_eq_22() -> None:
    q, w = paper.reference(np.array([0.0, 2.0]))
    e = math.exp(-1.0)
    assert q == pytest.approx([1 / (1 + e), e / (1 + e)], rel=1e-14)
    np.testing.assert_array_equal(q, w)


def test_hard_holds_its_guide_until_another_beats_it_by_the_margin() -> None:
    params, state = hard.pack({"margin": 0.2, "switch_time": 0.0}, np.ones(2)), np.zeros(3)
    held = []
    for p, fresh in [([0.55, 0.45], True), ([0.45, 0.55], False), ([0.42, 0.58], False),
                     ([0.30, 0.70], False), ([0.55, 0.45], False), ([0.65, 0.35], False)]:  # fmt: skip
        q, w = hard.reference(_maha_for(p), params, state, fresh, DT)
        assert q == pytest.approx(p, rel=1e-12) and w.sum() == 1.0
        held.append(int(np.argmax(w)))
    # 0.55 < 0.45 + 0.2 and 0.58 < 0.42 + 0.2 hold guide 0; 0.70 > 0.50 switches; back at
    # 0.55 vs 0.45 + 0.2 it stays on 1; 0.65 > 0.35 + 0.2 switches back.
    assert held == [0, 0, 0, 1, 1, 0]


def test_hard_cross_fades_to_the_new_guide_over_its_switch_time() -> None:
    params, state = hard.pack({"margin": 0.2, "switch_time": 0.01}, np.ones(2)), np.zeros(3)
    _, w = hard.reference(_maha_for([0.9, 0.1]), params, state, True, DT)
    np.testing.assert_array_equal(w, [1.0, 0.0])  # a reset takes the one-hot at once
    _, w = hard.reference(_maha_for([0.1, 0.9]), params, state, False, DT)
    assert w == pytest.approx([0.8, 0.2], rel=1e-12)  # dt/τ = 0.2 of the way
    _, w = hard.reference(_maha_for([0.1, 0.9]), params, state, False, DT)
    assert w == pytest.approx([0.64, 0.36], rel=1e-12)
    assert state[0] == 1.0


def test_confidence_scales_p_by_one_minus_normalised_entropy() -> None:
    params = confidence.pack({"power": 1.0}, np.ones(2))
    q, w = confidence.reference(_maha_for([0.5, 0.5]), params)
    assert w == pytest.approx([0.0, 0.0], abs=1e-15)  # not recognised: free
    q, w = confidence.reference(_maha_for([0.8, 0.2]), params)
    c = 1.0 - (-(0.8 * math.log(0.8) + 0.2 * math.log(0.2))) / math.log(2.0)
    assert c == pytest.approx(0.27807190511263774, rel=1e-12)
    assert w == pytest.approx([c * 0.8, c * 0.2], rel=1e-12)
    q, w = confidence.reference(_maha_for([1.0]), params)  # one guide: c = 1
    assert w == pytest.approx([1.0])
    q, w = confidence.reference(_maha_for([0.8, 0.2]), confidence.pack({"power": 2.0}, np.ones(2)))
    assert w == pytest.approx([c * c * 0.8, c * c * 0.2], rel=1e-12)


def test_escape_soft_weights_fade_with_distance() -> None:
    d = np.array([0.01, 0.05])
    q, w = escape.soft_weights(d, 20.0)
    s = np.exp(-20.0 * d)  # e^-0.2, e^-1
    assert q == pytest.approx(s / s.sum(), rel=1e-12)
    assert w == pytest.approx(s * s / s.sum(), rel=1e-12)
    # 1 m from both guides the weights are ~e^-20: the person is free; q stays defined.
    q, w = escape.soft_weights(np.array([1.0, 1.0]), 20.0)
    assert q == pytest.approx([0.5, 0.5]) and w.max() < 1e-8


def test_escape_fade_filter_and_tangent_removal_by_hand() -> None:
    state = np.zeros(2)
    params = escape.pack({"escape_factor": 20.0, "rate": 10.0}, np.ones(2))
    eps_sq = np.array([0.01**2, 0.05**2])
    escape.reference(eps_sq, params, state, True, DT)
    np.testing.assert_array_equal(state, [0.0, 0.0])  # a reset zeroes the fade
    escape.reference(eps_sq, params, state, False, DT)
    assert state == pytest.approx([DT * 10.0, 0.0])  # f_0 += dt·rate·(1 − 0)
    escape.reference(eps_sq, params, state, False, DT)
    assert state[0] == pytest.approx(0.02 + 0.002 * 10 * (1 - 0.02))
    # Guide 0 runs along x, guide 1 along y (tangent length 2 m, normalised away).
    jac = np.array([[2.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    F = np.array([[3.0, 4.0, 0.0], [1.0, 2.0, 5.0]])
    w = np.array([0.5, 0.25])
    # f = (1, 0): guide 1 loses its force along t_0 = x, weighted: −0.25·1·(x·F_1) x.
    assert escape.tangent_removal(w, F, jac, np.array([1.0, 0.0])) == pytest.approx([-0.25, 0, 0])
    # f = (1, 1): guide 0 also loses its component along t_1 = y: −0.5·4 y.
    assert escape.tangent_removal(w, F, jac, np.ones(2)) == pytest.approx([-0.25, -2.0, 0])
    # A stalled rail (J = 0) has no tangent: nothing removed along it.
    assert escape.tangent_removal(w, F, np.zeros((2, 3)), np.ones(2)) == pytest.approx([0, 0, 0])


def test_blend_posterior_confidence_and_arbitration_by_hand() -> None:
    lengths = np.array([1.0, 2.0])
    params = blend.pack({"beta": 10.0, "arbitration": "timid", "ramp": 0.5, "inference": "path"},
                        lengths, np.zeros((2, 3)), 20.0)  # fmt: skip
    state = np.zeros(3)
    phases0 = np.array([0.0, 0.0])
    eps_sq0 = np.array([0.0, 0.0])
    q, w = blend.reference(eps_sq0, phases0, np.zeros(3), params, state, True, DT)
    assert state == pytest.approx([0.0, 1.0, 2.0])  # C = 0, V(x0) = L
    assert q == pytest.approx([0.5, 0.5]) and w == pytest.approx([0.0, 0.0])  # no evidence
    # 0.1 s at 1 m/s: C = 0.1 m. Cart 0 moved to s = 0.1 with the wrist on it (V_0 = 0.9: no
    # detour); cart 1 stayed at s = 0.02, the wrist 8 cm off it (V_1 = 1.96 + 0.08).
    state[0] = 0.1 - DT
    q, w = blend.reference(np.array([0.0, 0.08**2]), np.array([0.1, 0.02]), np.array([1.0, 0, 0]),
                           params, state, False, DT)  # fmt: skip
    assert state[0] == pytest.approx(0.1)
    detour = np.array([0.1 + 0.9 - 1.0, 0.1 + 2.04 - 2.0])  # C + V − V(x0) = [0, 0.14]
    post = np.exp(-10 * detour) / np.exp(-10 * detour).sum()
    assert q == pytest.approx(post, rel=1e-12)
    c = (post.max() - 0.5) / 0.5
    assert w == pytest.approx(max(0.0, (c - 0.5) / 0.5) * post, rel=1e-12)  # timid
    assert blend.arbitration(c, True, 0.5) == pytest.approx(min(1.0, c / 0.5))  # aggressive
    assert blend.arbitration(0.3, False, 0.5) == 0.0 and blend.arbitration(0.3, True, 0.5) == 0.6


def test_blend_reads_a_push_by_hand() -> None:
    """inference=push: D_g += ‖F‖ dt / b_w · (1 − cos θ_g), P ∝ exp(−β D)."""
    ends = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    params = blend.pack({"beta": 50.0, "arbitration": "aggressive", "ramp": 0.5,
                         "inference": "push"}, np.ones(3), ends, 20.0)  # fmt: skip
    state = np.zeros(4)
    args = (np.zeros(3), np.zeros(3), np.zeros(3))
    blend.reference(*args, params, state, True, DT, np.zeros(3), np.zeros(3))
    assert state == pytest.approx(np.zeros(4))
    # The wrist blocked at the origin (no velocity), pushed 20 N along x for 10 ticks.
    push = np.array([20.0, 0.0, 0.0])
    for _ in range(10):
        q, w = blend.reference(*args, params, state, False, DT, np.zeros(3), push)
    step = 20.0 * DT / 20.0  # δ = ‖F‖ dt / b_w
    detour = 10 * step * np.array([0.0, 1.0, 1.0 - np.cos(np.pi / 4)])
    assert state[1:] == pytest.approx(detour, rel=1e-12)
    post = np.exp(-50 * detour) / np.exp(-50 * detour).sum()
    assert q == pytest.approx(post, rel=1e-12)
    c = (post.max() - 1 / 3) / (2 / 3)
    assert w == pytest.approx(min(1.0, c / 0.5) * post, rel=1e-12)
    # No push, no evidence: the detours stay.
    blend.reference(*args, params, state, False, DT, np.zeros(3), np.zeros(3))
    assert state[1:] == pytest.approx(detour, rel=1e-12)


# --------------------------------------------------------------- compiled == numpy
CODES = {"paper": PAPER, "hard": HARD, "escape": ESCAPE, "blend": BLEND, "confidence": CONFIDENCE}
VARIANTS = [(m, {}) for m in METHODS] + [("blend", {"inference": "push"}),
                                         ("blend", {"inference": "push", "arbitration": "aggressive"})]  # fmt: skip


@pytest.mark.parametrize(("name", "extra"), VARIANTS)
@pytest.mark.parametrize("n", [1, 2, 5])
def test_compiled_method_equals_its_numpy_reference(name: str, extra: dict, n: int) -> None:
    rng = np.random.default_rng(n + 10 * len(name))
    choice = assist.resolve(name, extra)
    params = choice.pack(rng.uniform(0.3, 1.5, n), rng.normal(size=(n, 3)) * 0.5, 20.0)
    fast, ref = np.zeros(choice.state_size(n)), np.zeros(choice.state_size(n))
    for t in range(40):
        maha = rng.uniform(0, 8, n)
        eps_sq = rng.uniform(0, 0.01, n)
        phases = np.clip(t / 40 + rng.uniform(-0.05, 0.05, n), 0, 1)
        xd = rng.normal(size=3) * 0.2
        x_r, f_h = rng.normal(size=3) * 0.3, rng.normal(size=3) * 15.0 * (t % 5 != 0)
        q, w = np.zeros(n), np.zeros(n)
        s_dot, jac_vm = rng.normal(size=n) * 0.3, rng.normal(size=(n, 3))
        compiled.weigh(CODES[name], params, fast, t == 0, DT, maha, eps_sq, phases, xd, x_r, f_h,
                       s_dot, jac_vm, q, w)  # fmt: skip
        q_ref, w_ref = reference_weigh(CODES[name], params, ref, t == 0, DT, maha, eps_sq, phases, xd,
                                       x_r, f_h, s_dot, jac_vm)  # fmt: skip
        np.testing.assert_allclose(q, q_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(w, w_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
        assert q.sum() == pytest.approx(1.0) and (w >= 0).all()


# --------------------------------------------------------------- controller tick
def _random_arm(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    A = rng.normal(size=(7, 7))
    return A @ A.T + 7 * np.eye(7), rng.normal(size=(6, 7)) * 0.5


def _tick_both(
    name: str, n: int, seed: int, tank: float | None, mode: str = "multi",
    params: dict | None = None,
) -> tuple:  # fmt: skip
    """Several ticks of the kernel and of the reference tick from one state; returns both."""
    rng = np.random.default_rng(seed)
    tank_cfg = TankConfig(True, 0.05, 2.0, 1.0) if tank is not None else None
    ctrl = ParallelGuideController(n, np.full(7, 1e6), DT, mode=mode, active=n - 1,
                                   tank=tank_cfg, method=name, method_params=params,
                                   guide_lengths=rng.uniform(0.3, 1.0, n),
                                   guide_ends=rng.normal(size=(n, 3)) * 0.5)  # fmt: skip
    M, J = _random_arm(rng)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    A = rng.normal(size=(n, 3, 3))
    ctrl.reset(rng.normal(size=7), Q, phases=rng.uniform(0, 1, n))
    if tank is not None:
        ctrl.state.tank[0] = tank
    ref_state = ifc.ControllerState(*(a.copy() for a in ctrl.state))
    ref_out = ifc.new_outputs(n, 7)
    x_r = rng.normal(size=3) * 0.05
    pushes = np.random.default_rng(seed + 1)  # apart, so the arm's draws are those of before
    for _ in range(5):
        robot = ifc.RobotState(
            x_r, Q, J[:3].copy(), J[3:].copy(), M, rng.normal(size=7), rng.normal(size=7),
            rng.normal(size=7), rng.normal(size=7) * 0.3, np.full(7, 1e6),
            np.linalg.solve(M, J.T).T.copy(), np.zeros(7), pushes.normal(size=3) * 15.0,
        )  # fmt: skip
        robot.m_qd[:] = M @ robot.qd  # what mj_mulM gives the env
        guides = ifc.GuideEval(x_r + rng.normal(size=(n, 3)) * 0.03, rng.normal(size=(n, 3)),
                               A @ A.transpose(0, 2, 1) * 1e-3 + np.eye(3) * 1e-4)  # fmt: skip
        reference_tick(ctrl.params, robot, guides, ref_state, ref_out)
        kernel.tick(ctrl.params, robot, guides, ctrl.state, ctrl.outputs, ctrl.workspace)
        for a, b in zip((*ctrl.state, *ctrl.outputs), (*ref_state, *ref_out), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    return ctrl


@pytest.mark.parametrize(("name", "extra"), VARIANTS)
@pytest.mark.parametrize(("n", "tank"), [(1, None), (2, None), (2, 1.0), (3, 0.06), (6, 2.0)])
def test_kernel_equals_the_reference_tick_for_every_method(
    name: str, extra: dict, n: int, tank: float | None
) -> None:
    ctrl = _tick_both(name, n, seed=n * 7 + len(name), tank=tank, params=extra)
    assert ctrl.probabilities.sum() == pytest.approx(1.0) and (ctrl.weights >= 0).all()


@pytest.mark.parametrize("mode", ["none", "single"])
def test_single_and_none_ignore_the_method_weights(mode: str) -> None:
    ctrl = _tick_both("blend", 3, seed=3, tank=None, mode=mode)
    expect = [0.0, 0.0, 1.0] if mode == "single" else [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(ctrl.weights, expect)
    np.testing.assert_array_equal(ctrl.removal_force, 0.0)


def test_escape_removal_is_paid_from_the_tank_and_stops_when_it_is_empty() -> None:
    # The wrist moves along rail 0, near its cart, the active guide.
    def run(tank: float) -> ParallelGuideController:
        ctrl = ParallelGuideController(2, np.full(7, 1e6), DT, method="escape",
                                       tank=TankConfig(True, 0.05, 2.0, 1.0))  # fmt: skip
        ctrl.reset(np.zeros(7), np.eye(3), phases=np.array([0.5, 0.5]))
        J = np.zeros((6, 7))
        J[:3, :3] = np.eye(3)
        qd = np.array([0.3, 0.1, 0.0, 0, 0, 0, 0])
        # Cart 1 trails the wrist along rail 0 and cannot follow (its rail is vertical): its
        # pull along rail 0 brakes the wrist, and removing it injects energy.
        means = np.array([[0.0, 0.02, 0.0], [-0.03, 0.0, 0.01]])
        jac = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        cov = np.stack([np.eye(3) * 1e-3] * 2)
        for t in range(30):
            if t == 29:
                ctrl.state.tank[0] = tank
            before = float(ctrl.state.tank[0])
            ctrl.tick(ctrl.robot_state(np.zeros(3), np.eye(3), J[:3], J[3:], np.eye(7),
                                       np.zeros(7), np.zeros(7), np.zeros(7), qd),
                      ifc.GuideEval(means, jac, cov))  # fmt: skip
            # The tank's budget of the tick: minus the weight change and the removal's work,
            # plus the dampers' dissipation, capped.
            e = ctrl.outputs.energy
            budget = before - e[ifc.E_WEIGHTS] - e[ifc.E_REMOVAL] + DT * e[ifc.E_DISSIPATION]
            if t > 0:
                assert ctrl.tank_energy == pytest.approx(min(budget, 2.0), rel=1e-12)
        return ctrl

    full = run(2.0)
    f_rem = full.removal_force
    power = float(f_rem @ full.wrist_velocity)
    assert np.linalg.norm(f_rem) > 0.01
    assert full.outputs.energy[ifc.E_REMOVAL] == pytest.approx(DT * power, rel=1e-12)
    assert power > 0.0  # this motion makes the removal inject energy
    empty = run(0.05)  # at the floor at the last tick: the tank cannot pay, no removal force
    assert np.linalg.norm(empty.removal_force) < 1e-9


# --------------------------------------------------------------- registry and errors
def test_available_lists_the_builtins_and_defaults_are_copies() -> None:
    assert assist.available()[:5] == METHODS
    d = assist.defaults("hard")
    d["margin"] = 0.9
    assert assist.defaults("hard") == {"margin": 0.2, "switch_time": 0.05}
    assert assist.resolve("escape", {"rate": 5.0}).params == {"escape_factor": 20.0, "rate": 5.0}


class Broken:
    """A factory that raises, for the error test."""

    def __init__(self, **kwargs: object) -> None:
        raise RuntimeError("no calibration file\nfound")


@pytest.mark.parametrize(
    ("method", "params", "match"),
    [
        ("pape", None, r"unknown assistance_method 'pape'; valid: paper, hard, escape, blend, confidence"),
        ("hard", {"margn": 0.1}, r"unknown assistance_params \['margn'\] for method 'hard'; valid: margin"),
        ("paper", {"k": 1.0}, r"valid: none"),
        ("hard", {"margin": 1.5}, r"margin=1.5 must lie in \[0, 1\)"),
        ("blend", {"arbitration": "bold"}, r"arbitration='bold'; valid: timid, aggressive"),
        ("escape", {"rate": -1.0}, r"rate=-1.0 must be a finite number > 0"),
        ("escape", {"rate": "fast"}, r"assistance_params of method 'escape': could not convert"),
        ("tests.test_assist:Broken", None, r"'tests.test_assist:Broken' failed: RuntimeError: no calibration file found"),
        ("no_such_module_xyz:make", None, r"'no_such_module_xyz:make': cannot import it"),
        ("math:pi", None, r"'math:pi' failed: TypeError"),
        ("collections:OrderedDict", None, r"built OrderedDict, which has no reset"),
    ],
)  # fmt: skip
def test_bad_method_or_parameter_is_one_valueerror_line(method: str, params: dict | None, match: str) -> None:
    with pytest.raises(ValueError, match=match) as err:
        assist.resolve(method, params)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("argv", "match"),
    [(["--method", "nope"], "unknown assistance_method 'nope'; valid: paper"),
     (["--method", "hard", "--method-param", "margn=0.1"], r"unknown assistance_params \['margn'\]"),
     (["--method", "tests.test_assist:Broken"], "failed: RuntimeError: no calibration file found")],
)  # fmt: skip
def test_pvf_stability_refuses_a_bad_method_in_one_line(
    argv: list[str], match: str, capsys: pytest.CaptureFixture[str], tmp_path: object
) -> None:
    from pvf_gym.cli import main

    with pytest.raises(SystemExit) as done:
        main(["stability", *argv, "--out", str(tmp_path), "--trials", "1"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pvf stability: ")
    assert re.search(match, err)
