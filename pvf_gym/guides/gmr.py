"""Gaussian mixture regression (GMR) of a 3-D position on a scalar phase.

A guide learned from demonstrations is a Gaussian mixture over ``(s, x, y, z)``: phase
is dimension 0, the wrist position in metres is dimensions 1..3. Conditioning the
mixture on the phase gives the three quantities the controller needs:

* the rail point ``mu(s)``, eq. (1) of the paper (``x_vm = f(s_vm)``);
* the rail tangent ``J(s) = d mu / ds`` used by eq. (2) (``xdot_vm = J_vm sdot_vm``) and
  by the phase dynamics eq. (7);
* the tube covariance ``Sigma(s)`` used by the activation weight eq. (22).

With per-component terms precomputed once (``sigma2_k`` is the phase variance of
component k, ``Sigma_xs,k`` its phase/position covariance column):

* ``b_k = Sigma_xs,k / sigma2_k`` (slope of component k's regression line),
* ``m_k(s) = mu_x,k + b_k (s - mu_s,k)``,
* ``S_k = Sigma_xx,k - Sigma_xs,k Sigma_xs,k^T / sigma2_k``,
* ``h_k(s) ∝ pi_k N(s; mu_s,k, sigma2_k)`` normalised in the log domain (log-sum-exp),
  so a phase far from every component never gives 0/0,
* ``mu = sum_k h_k m_k``,
* ``g_k = d log N(s; mu_s,k, sigma2_k) / ds = -(s - mu_s,k) / sigma2_k``, ``gbar = sum h_k g_k``,
* ``J = sum_k h_k b_k + sum_k h_k (g_k - gbar)(m_k - mu)``,
* ``Sigma(s) = sum_k h_k S_k + sum_k h_k (m_k - mu)(m_k - mu)^T``.

Derivation of J: ``dmu/ds = sum h_k dm_k/ds + sum (dh_k/ds) m_k``. ``dm_k/ds = b_k``.
Since ``log h_k = log pi_k + log N_k - log sum_j pi_j N_j``,
``dh_k/ds = h_k (g_k - sum_j h_j g_j) = h_k (g_k - gbar)``. Because
``sum_k h_k (g_k - gbar) = 0`` one may subtract ``mu`` from ``m_k`` without changing the
sum, which is the centred (numerically better) form above. ``test_gmr.py`` checks it
against central finite differences.

Phase-variance floor
--------------------
Where two narrow components meet, the responsibilities switch over a phase width of
order ``sigma2 / |mu_s,k - mu_s,k+1|`` and the second term of J (the derivative of the
responsibilities times the gap between the two regression lines) spikes. We therefore
floor each component's phase variance at :data:`PHASE_VAR_FLOOR` = ``4e-4`` (phase
units squared, i.e. a phase standard deviation of 0.02, that of a uniform bin of width
1/14). EM components of a K <= 10 fit are wider than that, so the floor only acts on
collapsed components, typically at the slow start or end of a reach. Measured on a
synthetic reach (arc-length phase) fitted with K = 6, 10, 15: without the floor the
largest ``|dJ/ds|`` on the rail was 137, 274 and 612 m, with it 8.6, 8.4 and 16 m (a floor
of 1e-3 gives 7.5-9 m; larger floors widen every component and so smooth the mean).
The floor is applied *keeping the regression line and the
conditional covariance of the component* (``b_k`` and ``S_k`` unchanged) and only
widening the component along the phase axis. This is exactly GMR on the equivalent
mixture returned by :func:`floor_phase_variance`, so every output stays a proper GMR
result; for components already wider than the floor nothing changes.

Hot path and reference
----------------------
:func:`gmr_reference` is the readable numpy version of the formulas above, one mixture
at a time. :class:`PackedGMR` packs N mixtures (padded to ``K_max`` components, with the
true count per guide stored in ``n_components``; padded slots are never read) and
:func:`gmr_kernel` evaluates all N in one compiled call without allocating. The tests
check the two agree to 1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

PHASE_VAR_FLOOR: float = 4e-4
"""Default floor on each component's phase variance, in (phase units)^2 (std 0.02)."""

_LOG_2PI = float(np.log(2.0 * np.pi))

# Layout of the last axis of PackedGMR.params.
_P_MU_S = 0
_P_INV_VAR = 1
_P_LOG_NORM = 2
_P_MU_X = 3  # 3 entries
_P_B = 6  # 3 entries
_P_S = 9  # 9 entries, row-major 3x3
N_PARAMS = 18


@dataclass(frozen=True)
class GMM:
    """A Gaussian mixture over ``(s, x, y, z)``: phase is dimension 0, position 1..3 (m).

    Validated at construction so a library can never hold a mixture that GMR cannot
    condition: shapes ``priors (K,)``, ``means (K, 4)``, ``covariances (K, 4, 4)``, all
    finite, priors non-negative and summing to 1 (within 1e-8), covariances symmetric
    (within 1e-10 relative) and positive definite. Arrays are stored as read-only float64
    copies; covariances are symmetrised, which leaves exactly symmetric input bit-exact.
    """

    priors: FloatArray
    means: FloatArray
    covariances: FloatArray

    def __post_init__(self) -> None:
        priors = np.array(self.priors, dtype=np.float64, copy=True)
        means = np.array(self.means, dtype=np.float64, copy=True)
        covs = np.array(self.covariances, dtype=np.float64, copy=True)
        if priors.ndim != 1 or priors.shape[0] < 1:
            raise ValueError(f"GMM priors must have shape (K,) with K >= 1, got {priors.shape}")
        k = priors.shape[0]
        if means.shape != (k, 4):
            raise ValueError(f"GMM means must have shape ({k}, 4), got {means.shape}")
        if covs.shape != (k, 4, 4):
            raise ValueError(f"GMM covariances must have shape ({k}, 4, 4), got {covs.shape}")
        for label, arr in (("priors", priors), ("means", means), ("covariances", covs)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"GMM {label} contain non-finite values (NaN or inf)")
        if np.any(priors < 0.0):
            raise ValueError(f"GMM priors must be >= 0, got {priors.tolist()}")
        if abs(priors.sum() - 1.0) > 1e-8:
            raise ValueError(f"GMM priors must sum to 1, they sum to {priors.sum()!r}")
        asym = np.abs(covs - np.swapaxes(covs, 1, 2)).max(axis=(1, 2))
        scale = np.abs(covs).max(axis=(1, 2))
        bad = np.nonzero(asym > 1e-10 * np.maximum(scale, 1e-300))[0]
        if bad.size:
            raise ValueError(f"GMM covariance of component {int(bad[0])} is not symmetric")
        covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        for j in range(k):
            try:
                np.linalg.cholesky(covs[j])
            except np.linalg.LinAlgError:
                raise ValueError(
                    f"GMM covariance of component {j} is not positive definite"
                ) from None
        for arr in (priors, means, covs):
            arr.setflags(write=False)
        object.__setattr__(self, "priors", priors)
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "covariances", covs)

    @property
    def n_components(self) -> int:
        """Number of components K."""
        return int(self.priors.shape[0])


def floor_phase_variance(gmm: GMM, floor: float = PHASE_VAR_FLOOR) -> GMM:
    """Return the mixture GMR actually conditions once the phase-variance floor applies.

    For each component with ``sigma2_k < floor`` the phase variance becomes ``floor``,
    while the regression slope ``b_k = Sigma_xs / sigma2`` and the conditional covariance
    ``S_k`` are kept: ``Sigma_xs' = b_k floor`` and ``Sigma_xx' = S_k + b_k b_k^T floor``.
    The component thus keeps its local line and tube and only spreads along the phase
    axis, which smooths the hand-over between neighbours (see the module docstring).
    Components at or above the floor are copied unchanged.
    """
    if not (floor >= 0.0 and np.isfinite(floor)):
        raise ValueError(f"phase variance floor must be finite and >= 0, got {floor!r}")
    covs = np.array(gmm.covariances, copy=True)
    for j in range(gmm.n_components):
        var = covs[j, 0, 0]
        if var >= floor:
            continue
        sxs = covs[j, 1:, 0]
        b = sxs / var
        s_cond = covs[j, 1:, 1:] - np.outer(sxs, sxs) / var
        covs[j, 0, 0] = floor
        covs[j, 1:, 0] = b * floor
        covs[j, 0, 1:] = b * floor
        covs[j, 1:, 1:] = s_cond + np.outer(b, b) * floor
    return GMM(gmm.priors, gmm.means, covs)


def _component_terms(
    gmm: GMM, floor: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per-component terms ``(mu_s, var, log_norm, mu_x, b, S)`` with the floor applied."""
    covs = gmm.covariances
    raw_var = covs[:, 0, 0]
    sxs = covs[:, 1:, 0]
    b = sxs / raw_var[:, None]
    s_cond = covs[:, 1:, 1:] - sxs[:, :, None] * sxs[:, None, :] / raw_var[:, None, None]
    var = np.maximum(raw_var, floor)
    with np.errstate(divide="ignore"):
        log_prior = np.log(gmm.priors / gmm.priors.sum())
    log_norm = log_prior - 0.5 * (_LOG_2PI + np.log(var))
    return gmm.means[:, 0].copy(), var, log_norm, gmm.means[:, 1:].copy(), b, s_cond


def gmr_reference(
    gmm: GMM, phases: FloatArray, phase_var_floor: float = PHASE_VAR_FLOOR
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Readable numpy GMR of one mixture at M phases (the formulas of the module docstring).

    Phases are clamped to [0, 1] like in the compiled kernel; J at a clamped phase is the
    one-sided derivative at the end point, so the rail tangent never vanishes there.

    Returns:
        ``(mu (M, 3), J (M, 3), Sigma (M, 3, 3))``.
    """
    s = np.clip(np.asarray(phases, dtype=np.float64).reshape(-1), 0.0, 1.0)
    mu_s, var, log_norm, mu_x, b, s_cond = _component_terms(gmm, phase_var_floor)
    d = s[:, None] - mu_s[None, :]  # (M, K)
    logits = log_norm[None, :] - 0.5 * d * d / var[None, :]
    logits = logits - logits.max(axis=1, keepdims=True)
    w = np.exp(logits)
    h = w / w.sum(axis=1, keepdims=True)  # (M, K) responsibilities
    m = mu_x[None, :, :] + b[None, :, :] * d[:, :, None]  # (M, K, 3)
    mu = np.einsum("mk,mkd->md", h, m)
    g = -d / var[None, :]
    gbar = np.sum(h * g, axis=1, keepdims=True)
    dm = m - mu[:, None, :]
    jac = h @ b + np.einsum("mk,mkd->md", h * (g - gbar), dm)
    cov = np.einsum("mk,kij->mij", h, s_cond) + np.einsum("mk,mki,mkj->mij", h, dm, dm)
    return mu, jac, cov


class PackedGMR:
    """N mixtures packed for :func:`gmr_kernel` (padding to ``K_max``, counts per guide).

    ``params[i, k]`` holds, for component k of guide i: ``mu_s``, ``1/sigma2`` (floored),
    ``log pi - 0.5 log(2 pi sigma2)``, ``mu_x`` (3), ``b`` (3) and ``S`` (3x3 row-major).
    Slots ``k >= n_components[i]`` are zero and never read by the kernel.
    """

    def __init__(self, gmms: list[GMM], phase_var_floor: float = PHASE_VAR_FLOOR) -> None:
        if not (phase_var_floor >= 0.0 and np.isfinite(phase_var_floor)):
            raise ValueError(f"phase_var_floor must be finite and >= 0, got {phase_var_floor!r}")
        n = len(gmms)
        k_max = max(g.n_components for g in gmms)
        params = np.zeros((n, k_max, N_PARAMS), dtype=np.float64)
        counts = np.zeros(n, dtype=np.int64)
        for i, gmm in enumerate(gmms):
            mu_s, var, log_norm, mu_x, b, s_cond = _component_terms(gmm, phase_var_floor)
            k = gmm.n_components
            counts[i] = k
            params[i, :k, _P_MU_S] = mu_s
            params[i, :k, _P_INV_VAR] = 1.0 / var
            params[i, :k, _P_LOG_NORM] = log_norm
            params[i, :k, _P_MU_X : _P_MU_X + 3] = mu_x
            params[i, :k, _P_B : _P_B + 3] = b
            params[i, :k, _P_S : _P_S + 9] = s_cond.reshape(k, 9)
        self.params: FloatArray = params
        self.n_components: NDArray[np.int64] = counts
        self.phase_var_floor = float(phase_var_floor)


@njit(cache=True, nogil=True)
def gmr_kernel(
    phases: FloatArray,
    n_components: NDArray[np.int64],
    params: FloatArray,
    means: FloatArray,
    jacobians: FloatArray,
    covariances: FloatArray,
) -> int:  # pragma: no cover - compiled; checked against gmr_reference in the tests
    """Compiled GMR of guide i at ``phases[i]`` for all i, written into the output arrays.

    Three passes over the components (max logit; weighted sums for mu, gbar, sum h b,
    sum h S; centred second moments for J and Sigma). Responsibilities are recomputed
    rather than stored so nothing is allocated.

    Returns:
        -1 on success, or the index of the first non-finite phase (outputs of that guide
        and later ones are then not written).
    """
    n = phases.shape[0]
    for i in range(n):
        s = phases[i]
        if not np.isfinite(s):
            return i
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
        kc = n_components[i]
        lmax = -np.inf
        for k in range(kc):
            d = s - params[i, k, 0]
            lg = params[i, k, 2] - 0.5 * d * d * params[i, k, 1]
            if lg > lmax:
                lmax = lg
        wsum = 0.0
        mu0 = 0.0
        mu1 = 0.0
        mu2 = 0.0
        gbar = 0.0
        jb0 = 0.0
        jb1 = 0.0
        jb2 = 0.0
        s00 = 0.0
        s01 = 0.0
        s02 = 0.0
        s11 = 0.0
        s12 = 0.0
        s22 = 0.0
        for k in range(kc):
            p = params[i, k]
            d = s - p[0]
            w = np.exp(p[2] - 0.5 * d * d * p[1] - lmax)
            wsum += w
            mu0 += w * (p[3] + p[6] * d)
            mu1 += w * (p[4] + p[7] * d)
            mu2 += w * (p[5] + p[8] * d)
            gbar += w * (-d * p[1])
            jb0 += w * p[6]
            jb1 += w * p[7]
            jb2 += w * p[8]
            s00 += w * p[9]
            s01 += w * p[10]
            s02 += w * p[11]
            s11 += w * p[13]
            s12 += w * p[14]
            s22 += w * p[17]
        inv = 1.0 / wsum
        mu0 *= inv
        mu1 *= inv
        mu2 *= inv
        gbar *= inv
        j0 = 0.0
        j1 = 0.0
        j2 = 0.0
        c00 = 0.0
        c01 = 0.0
        c02 = 0.0
        c11 = 0.0
        c12 = 0.0
        c22 = 0.0
        for k in range(kc):
            p = params[i, k]
            d = s - p[0]
            w = np.exp(p[2] - 0.5 * d * d * p[1] - lmax)
            e0 = p[3] + p[6] * d - mu0
            e1 = p[4] + p[7] * d - mu1
            e2 = p[5] + p[8] * d - mu2
            wg = w * (-d * p[1] - gbar)
            j0 += wg * e0
            j1 += wg * e1
            j2 += wg * e2
            c00 += w * e0 * e0
            c01 += w * e0 * e1
            c02 += w * e0 * e2
            c11 += w * e1 * e1
            c12 += w * e1 * e2
            c22 += w * e2 * e2
        means[i, 0] = mu0
        means[i, 1] = mu1
        means[i, 2] = mu2
        jacobians[i, 0] = (jb0 + j0) * inv
        jacobians[i, 1] = (jb1 + j1) * inv
        jacobians[i, 2] = (jb2 + j2) * inv
        a00 = (s00 + c00) * inv
        a01 = (s01 + c01) * inv
        a02 = (s02 + c02) * inv
        a11 = (s11 + c11) * inv
        a12 = (s12 + c12) * inv
        a22 = (s22 + c22) * inv
        covariances[i, 0, 0] = a00
        covariances[i, 0, 1] = a01
        covariances[i, 0, 2] = a02
        covariances[i, 1, 0] = a01
        covariances[i, 1, 1] = a11
        covariances[i, 1, 2] = a12
        covariances[i, 2, 0] = a02
        covariances[i, 2, 1] = a12
        covariances[i, 2, 2] = a22
    return -1
