"""The fitting steps the batch pipeline and the growing library share.

:mod:`pvf_gym.guides.learn` (every demo at once) and :mod:`pvf_gym.guides.grow` (demo by
demo) phase a demo the same way (the reference's arc length, :func:`reference_phase`, and
each demo's DTW alignment to it, :func:`dtw_phase`), subsample it evenly in phase
(:func:`phase_subsample`), fit the same GMM by EM (:func:`fit_gmm`) and choose its number of
components by the same rule (:func:`held_out_scores`, :func:`choose_k`). They live here,
below both, so that neither imports the other and the library module imports neither.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from pvf_gym.guides.gmr import GMM, PHASE_VAR_FLOOR, floor_phase_variance, gmr_reference

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_K = 5
"""Components of a guide learned from a single demo, which cannot be cross-validated."""
K_CANDIDATES: tuple[int, ...] = (3, 4, 5, 6, 8, 10)
"""Component counts tried by the leave-one-demo-out rule."""
MAX_LOO_FOLDS = 8
"""Default number of held-out demos the leave-one-demo-out rule scores each K on."""
K_RULE = (
    "leave-one-demo-out log-likelihood, smallest K within one paired standard error of the best"
)
"""How :func:`choose_k` chooses, as the libraries' diagnostics record it."""
_MIN_PER_BIN = 5
_LOG_2PI = math.log(2.0 * math.pi)


def reference_phase(reference: FloatArray, mode: str = "arclength") -> FloatArray:
    """Phase of each sample of the reference demo: its arc length or its time, in [0, 1].

    ``"arclength"``: cumulative path length of the reference, measured on a smoothed copy
    (moving average over T/25 samples) sampled at about 50 points, so sensor noise does
    not add length (for noise much smaller than the point spacing the excess is second
    order); then interpolated back to every sample. ``"time"``: normalised time.
    """
    t_len = reference.shape[0]
    if mode == "time":
        return np.linspace(0.0, 1.0, t_len)
    if mode != "arclength":
        raise ValueError(f"phase mode must be 'arclength' or 'time', got {mode!r}")
    w = max(1, t_len // 25)
    padded = np.concatenate(
        [np.repeat(reference[:1], w, 0), reference, np.repeat(reference[-1:], w, 0)]
    )
    kernel = np.ones(2 * w + 1) / (2 * w + 1)
    smooth = np.column_stack([np.convolve(padded[:, d], kernel, mode="valid") for d in range(3)])
    idx = np.unique(np.linspace(0, t_len - 1, min(t_len, 50)).round().astype(int))
    seg = np.linalg.norm(np.diff(smooth[idx], axis=0), axis=1)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    if cum[-1] <= 0.0:
        return np.linspace(0.0, 1.0, t_len)
    phase = np.interp(np.arange(t_len), idx, cum / cum[-1])
    phase[-1] = 1.0
    return phase


def dtw_phase(reference: FloatArray, demo: FloatArray, ref_phase: FloatArray) -> FloatArray:
    """Phase in [0, 1] of every sample of ``demo``, from its DTW path against ``reference``.

    Sample j gets the mean ``ref_phase`` of the reference samples the path matches it
    with; non-decreasing because the path is. The first and last samples are set to
    exactly 0 and 1: DTW paths join the corners, so they are matched with the reference
    ends (possibly among other reference samples, which the mean would blend in).
    """
    from dtaidistance import dtw_ndim

    path = np.asarray(dtw_ndim.warping_path(reference, demo, use_c=True), dtype=np.int64)
    counts = np.bincount(path[:, 1], minlength=demo.shape[0]).astype(np.float64)
    sums = np.bincount(path[:, 1], weights=ref_phase[path[:, 0]], minlength=demo.shape[0])
    phase = sums / counts
    phase[0] = 0.0
    phase[-1] = 1.0
    return phase


def phase_subsample(phase: FloatArray, n: int) -> IntArray:
    """Indices of at most n samples spread evenly in phase (first sample at or after each
    of n equally spaced phases). Unlike a time stride, this does not pile up samples
    where the operator moved slowly or paused (all at nearly one phase), which would
    otherwise make EM collapse a component there.
    """
    if n < 2:
        raise ValueError(f"fit_samples_per_demo must be >= 2, got {n}")
    idx = np.searchsorted(phase, np.linspace(0.0, 1.0, n), side="left")
    return np.unique(np.clip(idx, 0, phase.shape[0] - 1))


def _bin_init(x: FloatArray, k: int, reg_covar: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Weights, means and precisions of K equal phase bins (quantile bins if one is thin)."""
    s = x[:, 0]
    edges = np.linspace(0.0, 1.0, k + 1)
    idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, k - 1)
    if np.bincount(idx, minlength=k).min() < _MIN_PER_BIN:
        ranks = np.argsort(np.argsort(s, kind="stable"), kind="stable")
        idx = (ranks * k) // s.size
    weights = np.empty(k)
    means = np.empty((k, 4))
    precisions = np.empty((k, 4, 4))
    for j in range(k):
        xj = x[idx == j]
        weights[j] = xj.shape[0] / x.shape[0]
        means[j] = xj.mean(axis=0)
        cov = np.cov(xj, rowvar=False, bias=True) + reg_covar * np.eye(4)
        precisions[j] = np.linalg.inv(cov)
        precisions[j] = 0.5 * (precisions[j] + precisions[j].T)
    return weights, means, precisions


def fit_gmm(
    phases: list[FloatArray],
    positions: list[FloatArray],
    k: int,
    reg_covar: float = 1e-6,
    seed: int = 0,
    max_iter: int = 200,
) -> tuple[GMM, bool]:
    """EM fit of a K-component full-covariance GMM over (s, x, y, z), time-bin initialised.

    Returns the mixture (before the phase-variance floor) and whether EM converged.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    x = np.column_stack([np.concatenate(phases), np.concatenate(positions, axis=0)])
    w0, m0, p0 = _bin_init(x, k, reg_covar)
    gm = GaussianMixture(
        n_components=k,
        covariance_type="full",
        reg_covar=reg_covar,
        weights_init=w0,
        means_init=m0,
        precisions_init=p0,
        max_iter=max_iter,
        random_state=seed,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gm.fit(x)
    weights = gm.weights_ / gm.weights_.sum()
    covs = 0.5 * (gm.covariances_ + np.swapaxes(gm.covariances_, 1, 2))
    return GMM(weights, gm.means_, covs), bool(gm.converged_)


def mean_log_likelihood(
    gmm: GMM,
    phases: FloatArray,
    positions: FloatArray,
    repeatability: float = 0.0,
    phase_var_floor: float = PHASE_VAR_FLOOR,
) -> float:
    """Mean over samples of ``log N(x_j; mu(s_j), Sigma(s_j) + r^2 I)`` under a GMR tube.

    The density a guide stands for: its mean and its covariance, the two things the
    paper's weighting reads (eq. 22). ``repeatability`` r (m) widens the tube (the growing
    library's merge decision, :mod:`pvf_gym.guides.grow`); 0 scores the tube as fitted.

    Args:
        gmm: the mixture (as stored in a library, phase-variance floor applied).
        phases: (M,) phase of each sample in the mixture's frame.
        positions: (M, 3) sample positions (m).
        repeatability: r (m).
        phase_var_floor: the GMR floor the mixture is conditioned with.
    """
    mu, _, cov = gmr_reference(gmm, phases, phase_var_floor)
    cov = cov + (repeatability**2) * np.eye(3)[None, :, :]
    chol = np.linalg.cholesky(cov)
    diff = (np.asarray(positions, dtype=np.float64) - mu)[:, :, None]
    z = np.linalg.solve(chol, diff)[:, :, 0]
    logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    return float(np.mean(-0.5 * (np.sum(z * z, axis=1) + logdet + 3.0 * _LOG_2PI)))


def loo_folds(n_demos: int, max_folds: int = MAX_LOO_FOLDS) -> list[int]:
    """The held-out demos of the K rule: at most ``max_folds`` of ``n_demos``, spread evenly."""
    spread = np.linspace(0, n_demos - 1, min(max_folds, n_demos)).round().astype(int)
    return sorted(set(spread.tolist()))


def held_out_scores(
    phases: Sequence[FloatArray],
    positions: Sequence[FloatArray],
    k: int,
    folds: Sequence[int],
    reg_covar: float = 1e-6,
    seed: int = 0,
    phase_var_floor: float = PHASE_VAR_FLOOR,
) -> tuple[FloatArray, FloatArray]:
    """Per held-out demo j in ``folds``: the fit on the others at K = ``k``, scored on j.

    Returns ``(log_likelihood, rmse)``, each (len(folds),): the mean log-likelihood per
    sample of demo j under the GMR tube (:func:`mean_log_likelihood`) and the RMSE (m) of
    the GMR mean at its phases. The likelihood chooses K (:func:`choose_k`); the RMSE is
    reported beside it.
    """
    log_likelihood, rmse = [], []
    for j in folds:
        rest = [i for i in range(len(phases)) if i != j]
        gmm, _ = fit_gmm(
            [phases[i] for i in rest], [positions[i] for i in rest], k, reg_covar, seed
        )
        floored = floor_phase_variance(gmm, phase_var_floor)
        log_likelihood.append(
            mean_log_likelihood(floored, phases[j], positions[j], 0.0, phase_var_floor)
        )
        mu, _, _ = gmr_reference(floored, phases[j], phase_var_floor)
        rmse.append(math.sqrt(float(np.mean(np.sum((mu - positions[j]) ** 2, axis=1)))))
    return np.array(log_likelihood), np.array(rmse)


def choose_k(log_likelihoods: Mapping[int, FloatArray]) -> int:
    """The smallest K whose held-out log-likelihood is within one paired standard error of the best.

    ``log_likelihoods[K]`` holds one score per held-out demo, the same demos for every K
    (:func:`held_out_scores`). The best K has the highest mean; a smaller K is as good
    when its shortfall d_j = LL_best,j − LL_K,j, paired on the held-out demos, has a mean
    of at most its standard error s.d.(d)/√n: the one-standard-error rule of
    cross-validation (Hastie, Tibshirani & Friedman, *The Elements of Statistical
    Learning*, 2nd ed. 2009, Sec. 7.10). Scored on the held-out likelihood, not on the
    mean's error, because a guide is a density: the paper's weighting reads its
    covariance (eq. 22), and cross-validated likelihood is how a mixture's size is chosen
    (Smyth, Statistics and Computing 2000). Pairing removes what differs between held-out
    demos (an unusual demo scores low under every K), which dwarfs the differences
    between the K.
    """
    if not log_likelihoods:
        raise ValueError("choose_k needs the scores of at least one K")
    best = max(log_likelihoods, key=lambda k: (float(np.mean(log_likelihoods[k])), -k))

    def as_good(k: int) -> bool:
        shortfall = np.asarray(log_likelihoods[best]) - np.asarray(log_likelihoods[k])
        n = shortfall.size
        se = float(np.std(shortfall, ddof=1)) / math.sqrt(n) if n > 1 else 0.0
        return float(np.mean(shortfall)) <= se

    return int(min(k for k in log_likelihoods if as_good(k)))
