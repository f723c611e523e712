"""The Lyapunov analysis of a recorded trial, batches of trials and their summary."""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym.stability.trials import (
    ABS_TOLERANCE,
    CANDIDATES,
    CONVERGED_P,
    MAX_LISTED_RISES,
    P_SATURATED,
    THREAD_VARS,
    TRACE_STRIDE,
    ModelConstants,
    Trace,
    TrialConfig,
    TrialSpec,
    record_trial,
)

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------- analysis
def _quad(a: FloatArray, B: FloatArray, c: FloatArray) -> FloatArray:
    """Row-wise aᵀ B c over the leading axis."""
    return np.einsum("ti,tij,tj->t", a, B, c)


def independent_lyapunov(tr: Trace, k: float) -> FloatArray:
    """Eq. (12) recomputed from the recorded M (``mj_fullM``), errors and applied weights.

    The weights are the ones the controller applied (``controller.weights``): the
    probabilities p_i in "multi" mode, or the tank-limited blend on the way to them.
    ε_i = x_vm,i − x_r with x_vm,i the guide's mean at the phase the controller used.
    """
    eps = tr.means - tr.x[:, None, :]
    kinetic = 0.5 * _quad(tr.qd, tr.M, tr.qd)
    return kinetic + 0.5 * k * np.einsum("ti,ti->t", tr.w, np.einsum("tij,tij->ti", eps, eps))


def independent_storage(tr: Trace, c: ModelConstants) -> FloatArray:
    """H = V + E_orientation + E_posture recomputed with the reference potentials.

    V from :func:`independent_lyapunov`; the springs' potentials from
    :func:`~pvf_gym.control.redundancy.orientation_energy` (held R_des, K_R) and
    :func:`~pvf_gym.control.redundancy.posture_energy` (held q*, K_q), row by row.
    """
    from pvf_gym.control.redundancy import orientation_energy, posture_energy

    springs = np.array(
        [
            orientation_energy(R, c.R_des, c.K_R) + posture_energy(q, c.q_posture, c.K_q)
            for R, q in zip(tr.R, tr.q, strict=True)
        ]
    )
    return independent_lyapunov(tr, c.k) + springs


def _orientation_error(R: FloatArray, R_des: FloatArray) -> FloatArray:
    """e = ½ Σ_c r_c × r_c,des (T, 3) for rotations R (T, 3, 3): the rotational spring's
    restoring direction, −∇E_orientation / K_R (as ``redundancy.orientation_error``)."""
    return 0.5 * np.cross(np.swapaxes(R, 1, 2), R_des.T[None]).sum(axis=1)


def _rises(
    S: FloatArray,
    tol: FloatArray,
    ok: NDArray[np.bool_],
    h: float,
    d_phi: FloatArray,
    d_in_storage: FloatArray,
) -> dict[str, Any]:
    """Largest per-step increase of the storage S, and the steps that rise beyond ``tol``.

    ``d_phi[n]`` is D of eq. (14) integrated over step n → n+1, the jump of the weighted
    potential, plus the work of a method's force without a potential over that step, J; every rising step is listed with it as a power D = d_phi / h (the first
    ``MAX_LISTED_RISES``; the counts cover all). ``d_in_storage`` is the part of that jump
    S itself carries (all of it without the tank, none with it: the tank pays it), so
    ``rises_beyond_D`` counts the steps D does not account for.
    """
    dS = np.diff(S)
    excess = np.where(ok, dS - tol[:-1], -np.inf)
    rising = np.flatnonzero(excess > 0.0)
    D_rise = d_phi[rising] / h
    return {
        "rises_beyond_D": int(np.sum(excess - d_in_storage > 0.0)),
        "max_dV": float(np.max(np.where(ok, dS, -np.inf))) if ok.any() else 0.0,
        "max_excess": float(np.max(excess)) if ok.any() else 0.0,
        "violating_steps": int(rising.size),
        "violation": bool(rising.size),
        "first_violation_s": float(rising[0] + 1) * h if rising.size else None,
        "rises_without_positive_D": int(np.sum(D_rise <= 0.0)),
        "min_D_at_rise": float(D_rise.min()) if rising.size else None,
        "rises": [
            {"t": float(n + 1) * h, "dS": float(dS[n]), "tol": float(tol[n]), "D": float(D)}
            for n, D in zip(rising[:MAX_LISTED_RISES], D_rise[:MAX_LISTED_RISES], strict=True)
        ],
    }


def omega_max_sq(tr: Trace, c: ModelConstants) -> float:
    """Bound on ω² of the stiffest closed-loop mode at the start state (see package doc).

    Guide springs k λ_max(J_p M⁻¹ J_pᵀ), the rotational spring K_R λ_max(J_r M⁻¹ J_rᵀ)
    (K_R in N·m/rad, J_r M⁻¹ J_rᵀ the wrist's inverse rotational inertia) and the posture
    spring K_q λ_max(M⁻¹).
    """
    M0, Jp, Jr = tr.M[0], tr.J[0, :3], tr.J[0, 3:]
    guide = float(np.linalg.eigvalsh(Jp @ np.linalg.solve(M0, Jp.T)).max())
    rot = float(np.linalg.eigvalsh(Jr @ np.linalg.solve(M0, Jr.T)).max())
    mu = float(np.linalg.eigvalsh(np.linalg.inv(M0)).max())
    return max(c.k * guide, c.K_R * rot, c.K_q * mu)


def analyse_trial(tr: Trace, c: ModelConstants, names: Sequence[str]) -> dict[str, Any]:
    """All per-trial measures: convergence, the storages' rises with D, eq. (20)/(25)."""
    h = c.h
    T = len(tr.V)
    eps = tr.means - tr.x[:, None, :]
    e2 = np.einsum("tij,tij->ti", eps, eps)
    xd = np.einsum("tij,tj->ti", tr.J[:, :3], tr.qd)
    omega = np.einsum("tij,tj->ti", tr.J[:, 3:], tr.qd)
    eps_dot = tr.jac_vm * tr.s_dot[:, :, None] - xd[:, None, :]

    # D of eq. (14) over step n -> n+1 in discrete time: the weights jump at tick n+1,
    # with that tick's errors, by exactly ½ k Σ (w_{n+1} − w_n) ‖ε_{n+1}‖².
    d_phi = 0.5 * c.k * np.einsum("ti,ti->t", np.diff(tr.w, axis=0), e2[1:])
    # Work a method's force without a potential does over step n -> n+1 (escape's tangent
    # removal), computed by tick n: with D the whole non-passive injection of the step.
    injected = d_phi + tr.removal[:-1]

    # Ḣ at each state with the weights held: every power term of the model (11) and the
    # controller (the motor torque holds the guide force, the moment, posture and dampers).
    friction = np.einsum("ti,i,ti->t", tr.qd, c.damping, tr.qd)
    e_ori = _orientation_error(tr.R, c.R_des)
    H_dot_fixed = (
        -friction
        + np.einsum("ti,ti->t", tr.qd, tr.tau)
        + c.k * np.sum(tr.w * np.einsum("tgi,tgi->tg", eps, eps_dot), axis=1)
        - c.K_R * np.einsum("ti,ti->t", omega, e_ori)
        - c.K_q * np.einsum("ti,ti->t", c.q_posture[None] - tr.q, tr.qd)
    )
    # ṗ of the softmax of eq. (21)-(22) analytically, including the change of Σ_i(s_i)
    # along the rail: for eq. (25), and to compare the continuous-time D with the discrete
    # one (without the tank, where the applied weights are p).
    cov_inv = np.linalg.inv(tr.cov)
    cov_dot = np.gradient(tr.cov, h, axis=0) if T > 1 else np.zeros_like(tr.cov)
    si_e = np.einsum("tgij,tgj->tgi", cov_inv, eps)
    m_dot = 2.0 * np.einsum("tgi,tgi->tg", si_e, eps_dot) - np.einsum(
        "tgi,tgij,tgj->tg", si_e, cov_dot, si_e
    )
    p_dot = tr.p * (-0.5 * m_dot + 0.5 * np.sum(tr.p * m_dot, axis=1, keepdims=True))
    D_analytic = 0.5 * c.k * np.sum(p_dot * e2, axis=1)

    w2 = omega_max_sq(tr, c)
    bad = tr.contact | tr.constrained
    ok = ~(bad[:-1] | bad[1:])
    physical = {"paper": tr.V, "full": tr.H}
    d_in_storage = np.zeros_like(injected) if c.energy_tank else injected
    candidates = {
        cand: _rises(
            physical[cand] + tr.T,
            (h * h * w2) * np.abs(physical[cand]) + ABS_TOLERANCE,
            ok,
            h,
            injected,
            d_in_storage,
        )  # fmt: skip
        for cand in CANDIDATES
    }
    # The tank is filled at tick n with h times the power the dampers dissipate at state n,
    # i.e. with the energy the step n -> n+1 is about to dissipate; H_n + T_n holds that
    # credit before H has lost it. H + (the tank before tick n's fill) is what has been
    # earned so far: H_n + T_{n-1} − d_phi_n (the reset tick fills nothing).
    earned_violations = None
    if c.energy_tank and T > 1:
        earned = tr.H + np.concatenate([tr.T[:1], tr.T[:-1] - tr.d_phi[1:] - tr.removal[1:]])
        earned_tol = (h * h * w2) * np.abs(tr.H) + ABS_TOLERANCE
        earned_violations = int(np.sum(ok & (np.diff(earned) > earned_tol[:-1])))
    # The integration residual: ΔH_n − D_n − h Ḣ_n with the weights' exact discrete jump
    # D_n; what remains is the fixed-weight flow's integration error.
    tol_full = (h * h * w2) * np.abs(tr.H[:-1]) + ABS_TOLERANCE
    inner = ok.copy()
    inner[:2] = False  # np.gradient is one-sided at the ends
    inner[-2:] = False

    def worst(residual: FloatArray) -> float:
        return float(np.max(residual[inner] / tol_full[inner])) if inner.any() else 0.0

    ratio = worst(np.abs(np.diff(tr.H) - d_phi - h * H_dot_fixed[:-1]))
    analytic_ratio = None if c.energy_tank else worst(np.abs(h * D_analytic[:-1] - d_phi))

    # Condition (20) and eq. (23)-(25) on unsaturated two-guide steps, for the probabilities.
    cond20: float | None = None
    eq25: float | None = None
    n_informative = 0
    if tr.p.shape[1] == 2 and T > 1:
        dp1 = np.diff(tr.p[:, 0])
        informative = (tr.p[:-1, 0] * tr.p[:-1, 1] > P_SATURATED) & (dp1 != 0.0) & ok
        closer = np.sign(np.sqrt(e2[:-1, 1]) - np.sqrt(e2[:-1, 0]))
        predicted = np.sign(
            np.einsum("ti,ti->t", eps_dot[:-1, 1], si_e[:-1, 1])
            - np.einsum("ti,ti->t", eps_dot[:-1, 0], si_e[:-1, 0])
        )
        n_informative = int(informative.sum())
        if n_informative:
            cond20 = float(np.mean(np.sign(dp1[informative]) == closer[informative]))
            eq25 = float(np.mean(np.sign(dp1[informative]) == predicted[informative]))

    final_p = tr.p[-1]
    best = int(np.argmax(final_p))
    converged = names[best] if final_p[best] > CONVERGED_P else "none"
    qd_next = tr.qd[1:]
    return {
        "converged": converged,
        "final_p": final_p.tolist(),
        "final_phases": tr.s[-1].tolist(),
        "final_error": float(np.sqrt(e2[-1, best])),
        "final_speed": float(np.linalg.norm(xd[-1])),
        "duration": float((T - 1) * h),
        "contact_steps": int(tr.contact.sum()),
        "constrained_steps": int(tr.constrained.sum()),
        "saturated_steps": int(tr.saturated.sum()),
        "V0": float(tr.V[0]),
        "V_final": float(tr.V[-1]),
        "H0": float(tr.H[0]),
        "H_final": float(tr.H[-1]),
        "T0": float(tr.T[0]),
        "T_final": float(tr.T[-1]),
        "candidates": candidates,
        "work": {
            "joint_friction": float(
                -h * np.einsum("ti,i,ti->t", qd_next, c.damping, qd_next).sum()
            ),
            "weight_changes": float(d_phi.sum()),
            "weight_injection": float(np.maximum(d_phi, 0.0).sum()),
            "removal_work": float(tr.removal[:-1].sum()),
        },
        "max_positive_D": float(np.max(np.where(ok, d_phi, 0.0), initial=0.0)) / h,
        "earned_tank_violating_steps": earned_violations,
        "tank_weight_energy_mismatch": (
            float(np.max(np.abs(d_phi - tr.d_phi[1:]), initial=0.0)) if c.energy_tank else None
        ),
        "omega_max": math.sqrt(w2),
        "integration_residual_ratio": ratio,
        "analytic_D_residual_ratio": analytic_ratio,
        "condition20_fraction": cond20,
        "eq25_agreement": eq25,
        "informative_steps": n_informative,
        "_traces": {
            "t": (np.arange(T) * h)[::TRACE_STRIDE].tolist(),
            "paper": (tr.V + tr.T)[::TRACE_STRIDE].tolist(),
            "full": (tr.H + tr.T)[::TRACE_STRIDE].tolist(),
            "tank": tr.T[::TRACE_STRIDE].tolist(),
            "p": tr.p[::TRACE_STRIDE].tolist(),
            "x": tr.x[::TRACE_STRIDE].tolist(),
        },
    }


def run_trial(spec: TrialSpec) -> dict[str, Any]:
    """Record and analyse one trial; the JSON-ready per-trial record (worker entry point)."""
    tr, consts, start = record_trial(spec)
    names = start.pop("names")
    result = analyse_trial(tr, consts, names)
    traces = result.pop("_traces")
    if spec.keep_trace:
        result["trace"] = traces
    return {"index": spec.index, "seed": spec.seed, **start, **result}


# --------------------------------------------------------------------------- batches
def make_specs(n: int, seed: int, config: TrialConfig, n_traces: int = 0) -> list[TrialSpec]:
    """``n`` trials with independent seeds spawned from ``seed`` (order-independent)."""
    if n < 1:
        raise ValueError(f"number of trials {n} must be >= 1")
    children = np.random.SeedSequence(seed).spawn(n)
    return [
        TrialSpec(i, int(ch.generate_state(1)[0]), config, keep_trace=i < n_traces)
        for i, ch in enumerate(children)
    ]


def _worker_init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")


def run_trials(
    specs: Sequence[TrialSpec],
    workers: int | None = None,
    progress: Callable[[Iterable[Any], int], Iterable[Any]] | None = None,
) -> list[dict[str, Any]]:
    """Run the trials over ``workers`` spawned processes (1 = in this process), in order.

    BLAS thread variables are set to 1 in the environment the workers inherit, so each
    worker uses one core.
    """
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    if n_workers < 1:
        raise ValueError(f"workers={workers} must be >= 1")
    wrap = progress or (lambda it, total: it)
    if n_workers == 1:
        return [r for r in wrap(map(run_trial, specs), len(specs))]
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    os.environ.update({v: "1" for v in THREAD_VARS})
    try:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(min(n_workers, len(specs)), initializer=_worker_init) as pool:
            out = list(wrap(pool.imap_unordered(run_trial, specs), len(specs)))
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old
    return sorted(out, key=lambda r: r["index"])


def summarize(
    trials: Sequence[dict[str, Any]], names: Sequence[str], storage: str = "full"
) -> dict[str, Any]:
    """The top-level keys of ``stability.json`` for the chosen ``storage``, and every candidate's.

    ``storage`` ("paper" = V of eq. 12, "full" = H; each plus the tank's T) picks which
    candidate the top-level ``lyapunov_violations``, ``max_dV`` and the D counts describe;
    ``rises_by_storage`` gives the trials with a rise for both.
    """
    if storage not in CANDIDATES:
        raise ValueError(f"unknown storage {storage!r}; valid: {CANDIDATES}")
    converged = {name: 0 for name in [*names, "none"]}
    for t in trials:
        converged[t["converged"]] = converged.get(t["converged"], 0) + 1
    fractions = [t["condition20_fraction"] for t in trials if t["condition20_fraction"] is not None]
    weights = [t["informative_steps"] for t in trials if t["condition20_fraction"] is not None]
    eq25 = [t["eq25_agreement"] for t in trials if t["eq25_agreement"] is not None]
    cands = {}
    for cand in CANDIDATES:
        rows = [t["candidates"][cand] for t in trials]
        cands[cand] = {
            "lyapunov_violations": int(sum(r["violation"] for r in rows)),
            "max_dV": float(max(r["max_dV"] for r in rows)),
            "max_excess": float(max(r["max_excess"] for r in rows)),
            "violating_steps": int(sum(r["violating_steps"] for r in rows)),
            "rises_without_positive_D": int(sum(r["rises_without_positive_D"] for r in rows)),
            "rises_beyond_D": int(sum(r["rises_beyond_D"] for r in rows)),
            "violating_trials": [t["index"] for t, r in zip(trials, rows, strict=True)
                                 if r["violation"]],
        }  # fmt: skip
    work = {key: float(np.mean([t["work"][key] for t in trials])) for key in trials[0]["work"]}
    mismatch = [t["tank_weight_energy_mismatch"] for t in trials]
    analytic = [t["analytic_D_residual_ratio"] for t in trials]
    earned = [t["earned_tank_violating_steps"] for t in trials]
    chosen = cands[storage]
    return {
        "trials": len(trials),
        "storage": storage,
        "lyapunov_violations": chosen["lyapunov_violations"],
        "max_dV": chosen["max_dV"],
        "rises_by_storage": {cand: cands[cand]["lyapunov_violations"] for cand in CANDIDATES},
        "rises_without_positive_D": chosen["rises_without_positive_D"],
        "rises_beyond_D": chosen["rises_beyond_D"],
        "condition20_fraction": (
            float(np.average(fractions, weights=weights)) if sum(weights) > 0 else None
        ),
        "condition20_trials": len(fractions),
        "eq25_agreement": float(np.average(eq25, weights=weights)) if sum(weights) > 0 else None,
        "converged": converged,
        "candidates": cands,
        "mean_work": work,
        "max_positive_D": float(max(t["max_positive_D"] for t in trials)),
        "max_integration_residual_ratio": float(
            max(t["integration_residual_ratio"] for t in trials)
        ),
        "max_analytic_D_residual_ratio": (
            None if analytic[0] is None else float(max(a or 0.0 for a in analytic))
        ),
        "contact_trials": int(sum(t["contact_steps"] > 0 for t in trials)),
        "constrained_trials": int(sum(t["constrained_steps"] > 0 for t in trials)),
        "saturated_trials": int(sum(t["saturated_steps"] > 0 for t in trials)),
        "earned_tank_violations": (
            None if earned[0] is None else int(sum((e or 0) > 0 for e in earned))
        ),
        "max_tank_weight_energy_mismatch": (
            None if mismatch[0] is None else float(max(m or 0.0 for m in mismatch))
        ),
        "max_final_error": float(max(t["final_error"] for t in trials)),
    }
