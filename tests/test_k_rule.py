"""How a guide's number of components is chosen: held-out likelihood, one paired standard error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from pvf_gym.guides.fitting import choose_k, mean_log_likelihood
from pvf_gym.guides.gmr import GMM, gmr_reference
from pvf_gym.guides.learn import learn_library


def test_choose_k_takes_the_smallest_k_within_one_paired_standard_error() -> None:
    """By hand: K = 4 falls short of the best (5) by 0.01 ± s.e. 0.0129, so 4 is as good;
    K = 3 falls short by 1 on every held-out demo, so it is not."""
    scores = {
        3: np.array([1.0, 1.0, 1.0, 1.0]),
        4: np.array([2.00, 2.02, 1.98, 2.04]),
        5: np.array([2.03, 2.00, 2.01, 2.04]),
    }
    # shortfall of 4: [0.03, -0.02, 0.03, 0.00], mean 0.01, s.d. 0.0245, s.e. 0.01225
    assert choose_k(scores) == 4
    scores[4] = scores[5] - np.array([0.03, 0.02, 0.03, 0.02])  # short on every demo alike
    assert choose_k(scores) == 5
    assert choose_k({6: np.array([0.0])}) == 6
    with pytest.raises(ValueError, match="at least one K"):
        choose_k({})


def test_mean_log_likelihood_is_the_gaussian_of_the_gmr_tube() -> None:
    """Against scipy's multivariate normal at the GMR mean and covariance, widened by r² I."""
    rng = np.random.default_rng(4)
    means = np.column_stack([[0.2, 0.7], rng.normal(0.0, 0.1, (2, 3))])
    covs = np.stack([np.diag([0.02, 1e-4, 2e-4, 3e-4]), np.diag([0.02, 2e-4, 1e-4, 4e-4])])
    gmm = GMM(np.array([0.5, 0.5]), means, covs)
    phases = np.array([0.1, 0.4, 0.9])
    points = rng.normal(0.0, 0.05, (3, 3))
    mu, _, cov = gmr_reference(gmm, phases)
    r = 0.01
    expected = np.mean(
        [multivariate_normal(mu[i], cov[i] + r * r * np.eye(3)).logpdf(points[i]) for i in range(3)]
    )
    assert mean_log_likelihood(gmm, phases, points, r) == pytest.approx(expected, rel=1e-10)


def test_demos_that_agree_at_their_ends_get_a_tube_narrow_there() -> None:
    """A fan of demos: the same start and goal, spread 3 cm s.d. in the middle.

    The mean is as good at K = 3 as at 10 (every demo's offset is its own, so the held-out
    error of the mean is flat), but K = 3 blurs the tube at the start to 1 cm, where the
    demos agree to 0.5 mm; the paper's weighting (eq. 22) would give such a guide weight
    near the start that its demos never earned. The likelihood rule takes more components
    and a tube near the true spread.
    """
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 1.0, 150)
    demos = []
    for _ in range(16):
        offset = rng.normal(0.0, 0.03) * np.sin(np.pi * s)
        line = np.column_stack([0.5 + 0.0 * s, -0.4 + 0.4 * s, 0.3 + 0.2 * s + offset])
        demos.append(line + rng.normal(0.0, 5e-4, line.shape))
    chosen, _ = learn_library(demos, n_clusters=1)
    three, _ = learn_library(demos, n_clusters=1, n_components=3)
    rmse = chosen.metadata["diagnostics"]["guides"][0]["loo_rmse_mm"]
    assert max(rmse.values()) < 1.03 * min(rmse.values())  # the mean cannot tell the K apart
    assert chosen.gmms[0].n_components > 3

    def sigma_z(lib: object, phase: float) -> float:
        _, _, cov = lib.evaluate_reference(np.array([phase]))  # type: ignore[attr-defined]
        return float(np.sqrt(cov[0, 2, 2]))

    assert sigma_z(chosen, 0.0) < 0.5 * sigma_z(three, 0.0)
    true = 0.03 * np.sin(np.pi * 0.05)
    assert abs(sigma_z(chosen, 0.05) - true) < abs(sigma_z(three, 0.05) - true)
