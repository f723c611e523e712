"""Learning pipeline: DTW clustering purity, K selection, guide quality, determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvf_gym.guides import GuideLibrary, cluster_purity, demos_sha256, learn_library
from pvf_gym.guides.demos import synthetic_demos
from pvf_gym.guides.fitting import K_RULE, choose_k
from pvf_gym.guides.learn import (
    K_CANDIDATES,
    ClusterNamesError,
    dtw_phase,
    name_by_endpoints,
    names_from_goals,
    reference_phase,
)

SMALL = {"length_range": (120, 200)}


@pytest.fixture(scope="module")
def three_shapes() -> tuple[list[np.ndarray], np.ndarray]:
    return synthetic_demos(np.random.default_rng(0), n_per_shape=4, n_shapes=3, warp=0.6, **SMALL)


@pytest.fixture(scope="module")
def learned(three_shapes: tuple[list[np.ndarray], np.ndarray]) -> tuple[GuideLibrary, np.ndarray]:
    return learn_library(three_shapes[0], seed=0)


def test_auto_clusters_are_pure(
    three_shapes: tuple[list[np.ndarray], np.ndarray], learned: tuple[GuideLibrary, np.ndarray]
) -> None:
    lib, labels = learned
    assert labels.shape == (len(three_shapes[0]),) and labels.dtype.kind == "i"
    assert cluster_purity(labels, three_shapes[1]) == 1.0
    assert len(lib) == 3 and lib.names == ["guide_0", "guide_1", "guide_2"]
    assert labels[0] == 0  # clusters numbered by first demo index
    firsts = [int(np.argmax(labels == c)) for c in range(3)]
    assert firsts == sorted(firsts)


@pytest.mark.parametrize("seed", [1, 2])
def test_four_and_five_shapes_are_pure(seed: int) -> None:
    demos, true = synthetic_demos(
        np.random.default_rng(seed),
        n_per_shape=3,
        n_shapes=3 + seed,
        warp=0.6,
        length_range=(60, 120),
    )
    lib, labels = learn_library(demos, n_components=3, seed=seed)
    assert len(lib) == 3 + seed
    assert cluster_purity(labels, true) == 1.0


def test_one_shape_gives_one_cluster() -> None:
    demos, _ = synthetic_demos(np.random.default_rng(3), n_per_shape=6, n_shapes=1, **SMALL)
    lib, labels = learn_library(demos, n_components=4)
    assert len(lib) == 1 and np.all(labels == 0)


def test_diagnostics_and_metadata(
    three_shapes: tuple[list[np.ndarray], np.ndarray], learned: tuple[GuideLibrary, np.ndarray]
) -> None:
    lib, labels = learned
    meta = lib.metadata
    assert meta["demos_sha256"] == demos_sha256(three_shapes[0])
    assert meta["learning"]["seed"] == 0 and meta["learning"]["linkage"] == "average"
    diag = meta["diagnostics"]
    assert diag["labels"] == labels.tolist() and diag["n_clusters"] == 3
    assert max(diag["silhouette"].values()) == diag["silhouette"]["3"]
    for g, gmm in zip(diag["guides"], lib.gmms, strict=True):
        assert g["n_components"] == gmm.n_components and g["n_components"] in K_CANDIDATES
        rmse = g["loo_rmse_mm"]
        assert set(rmse) == {str(k) for k in K_CANDIDATES} == set(g["loo_log_likelihood"])
        scores = {int(k): np.array(v) for k, v in g["loo_log_likelihood"].items()}
        assert g["n_components"] == choose_k(scores) and g["k_rule"] == K_RULE
        assert g["loo_rmse_mm_chosen"] == rmse[str(g["n_components"])]
        assert 0.1 < min(rmse.values()) < 20.0  # mm: noise and per-demo offsets are a few mm


def test_learned_guides_follow_the_shapes(
    three_shapes: tuple[list[np.ndarray], np.ndarray], learned: tuple[GuideLibrary, np.ndarray]
) -> None:
    demos, _ = three_shapes
    lib, labels = learned
    grid = np.linspace(0.0, 1.0, 201)
    for c in range(len(lib)):
        members = [d for d, lab in zip(demos, labels, strict=True) if lab == c]
        rails = [lib.evaluate(np.full(len(lib), s)) for s in grid]
        mu = np.array([r[0][c] for r in rails])
        jac = np.array([r[1][c] for r in rails])
        cov = np.array([r[2][c] for r in rails])
        for end, idx in ((mu[0], 0), (mu[-1], -1)):
            mean_end = np.mean([d[idx] for d in members], axis=0)
            assert np.linalg.norm(end - mean_end) < 0.01
        # Every demo sample lies near the rail (within 2 cm of some rail point).
        for d in members:
            dist = np.linalg.norm(d[:, None, :] - mu[None, :, :], axis=2).min(axis=1)
            assert dist.max() < 0.02
        speed = np.linalg.norm(jac, axis=1)
        assert speed.min() > 0.3 * speed.max()  # arc-length phase: no stall at the ends
        assert np.all(np.linalg.eigvalsh(cov) > 0.0)


def test_deterministic_and_round_trip(
    three_shapes: tuple[list[np.ndarray], np.ndarray], tmp_path: Path
) -> None:
    demos = three_shapes[0]
    a, la = learn_library(demos, n_components=4, seed=5)
    b, lb = learn_library([d.copy() for d in demos], n_components=4, seed=5)
    np.testing.assert_array_equal(la, lb)
    for ga, gb in zip(a.gmms, b.gmms, strict=True):
        assert ga.means.tobytes() == gb.means.tobytes()
        assert ga.covariances.tobytes() == gb.covariances.tobytes()
        assert ga.priors.tobytes() == gb.priors.tobytes()
    assert a.metadata["diagnostics"] == b.metadata["diagnostics"]
    back = GuideLibrary.load(a.save(tmp_path / "learned.npz"))
    for ga, gb in zip(a.gmms, back.gmms, strict=True):
        assert ga.covariances.tobytes() == gb.covariances.tobytes()
    assert back.metadata["diagnostics"] == a.metadata["diagnostics"]
    renamed = back.with_names(["upper", "lower", "side"])
    assert renamed.names == ["upper", "lower", "side"]
    assert renamed.metadata["demos_sha256"] == a.metadata["demos_sha256"]


def test_given_cluster_count(three_shapes: tuple[list[np.ndarray], np.ndarray]) -> None:
    lib, labels = learn_library(three_shapes[0], n_clusters=2, n_components=3)
    assert len(lib) == 2 and set(labels.tolist()) == {0, 1}
    assert lib.metadata["diagnostics"]["cluster_rule"] == "given"


def test_input_validation(three_shapes: tuple[list[np.ndarray], np.ndarray]) -> None:
    demos = three_shapes[0]
    with pytest.raises(ValueError, match=">= 2 demos"):
        learn_library(demos[:1])
    with pytest.raises(ValueError, match="demo 1 has 9 samples"):
        learn_library([demos[0], demos[1][:9]])
    bad = demos[1].copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="demo 1 contains NaN"):
        learn_library([demos[0], bad])
    with pytest.raises(ValueError, match=r"demo 0 must have shape \(T, 3\)"):
        learn_library([demos[0][:, :2], demos[1]])
    with pytest.raises(ValueError, match="n_clusters"):
        learn_library(demos, n_clusters=0)
    with pytest.raises(ValueError, match="phase mode"):
        learn_library(demos, phase="speed")


def test_cluster_purity() -> None:
    assert cluster_purity([0, 0, 1, 1], ["a", "a", "b", "b"]) == 1.0
    assert cluster_purity([1, 1, 0, 0], ["a", "a", "b", "b"]) == 1.0
    assert cluster_purity([0, 0, 0, 0], ["a", "a", "b", "b"]) == 0.5
    assert cluster_purity([0, 0, 0, 1], ["a", "b", "a", "b"]) == 0.75
    with pytest.raises(ValueError, match="equal-length"):
        cluster_purity([0, 1], ["a"])


def test_dtw_phase_is_monotone_and_spans_unit_interval(
    three_shapes: tuple[list[np.ndarray], np.ndarray],
) -> None:
    demos, true = three_shapes
    ref = demos[0]
    ref_ph = reference_phase(ref)
    np.testing.assert_allclose(dtw_phase(ref, ref, ref_ph), ref_ph, atol=1e-15)
    same = [d for d, t in zip(demos, true, strict=True) if t == true[0]]
    for d in same[1:]:
        ph = dtw_phase(ref, d, ref_ph)
        assert ph[0] == 0.0 and ph[-1] == 1.0 and np.all(np.diff(ph) >= 0.0)
    np.testing.assert_allclose(reference_phase(ref, "time"), np.linspace(0, 1, ref.shape[0]))


def test_names_given_to_learn_library_are_checked_before_em(
    three_shapes: tuple[list[np.ndarray], np.ndarray],
) -> None:
    demos = three_shapes[0]
    lib, _ = learn_library(demos, n_components=3, names=["a", "b", "c"])
    assert lib.names == ["a", "b", "c"]
    with pytest.raises(ClusterNamesError, match=r"2 names \(a,b\) for 3 clusters of 4, 4, 4"):
        learn_library(demos, n_components=3, names=["a", "b"])
    with pytest.raises(ClusterNamesError, match="distinct"):
        learn_library(demos, n_components=3, names=["a", "a", "b"])


def test_goal_naming_falls_back_with_a_reason(learned: tuple[GuideLibrary, np.ndarray]) -> None:
    lib, _ = learned
    ends, _, _ = lib.evaluate(np.ones(len(lib)))
    goals = {f"task{i}": end + 0.02 for i, end in enumerate(ends)}
    names, reason = names_from_goals(lib, goals)
    assert names == ["task0", "task1", "task2"] and reason is None
    assert name_by_endpoints(lib, goals).names == names

    fallback = ["guide_0", "guide_1", "guide_2"]
    shared = {"one": ends[0], "other": ends[0] + 1.0}  # every guide ends nearest "one"
    names, reason = names_from_goals(lib.with_names(["x", "y", "z"]), shared, max_distance=10.0)
    assert names == fallback and reason == "guides 0 and 1 both end nearest the goal 'one'"
    names, reason = names_from_goals(lib, {"a": ends[0], "b": ends[1], "c": ends[2] + 0.2})
    assert (
        names == fallback
        and reason == "guide 2 ends 0.35 m from its nearest goal 'c', more than 0.1 m"
    )
    assert names_from_goals(lib, {}) == (fallback, "the scene has no goal_<task> sites")
    assert name_by_endpoints(lib.with_names(["x", "y", "z"]), shared).names == fallback
