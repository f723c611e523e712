"""Learn a guide library from demonstrations (the paper's Sec. V-A, after its ref. [19]).

Pipeline, all deterministic for a given ``seed``:

1. **Validate** the demos: >= 2 arrays of shape (T_j, 3), T_j >= 10, finite.
2. **DTW distances** between all pairs with ``dtaidistance.dtw_ndim.distance_matrix_fast``
   (C; falls back to the pure-Python ``distance_matrix`` with a warning when the C
   extension is missing; the backend used is stored in the metadata). Each demo is first
   linearly resampled to ``dtw_samples`` (100) points over its duration, which makes the
   distances comparable between slow and fast demos (a DTW sum grows with length) and
   keeps the matrix cheap; DTW still absorbs the local time warps.
3. **Hierarchical clustering**: scipy ``linkage`` with method ``"average"`` on the
   condensed DTW matrix (not ``ward``, which assumes Euclidean input), cut with
   ``fcluster(criterion="maxclust")``. If ``n_clusters`` is None, k is chosen by the
   **silhouette** on the precomputed DTW distances over k = 2..min(6, n-1), taking the
   best (smallest k on ties); if that best silhouette is below
   :data:`SILHOUETTE_MIN` = 0.5 ("reasonable structure" in Kaufman & Rousseeuw) or
   n < 3, there is one cluster. Clusters are numbered by their first demo index.
4. **Phase**: the DTW-aligned phase against the cluster's *medoid* demo (least summed
   DTW distance to its cluster mates). The medoid's samples get their normalised
   **arc length** (``phase="arclength"``, default; ``"time"`` gives its normalised
   time); sample j of any demo gets the mean medoid phase over the medoid samples its
   DTW path matches it with. Why not plain normalised time t/T: operators vary their
   speed *within* a motion, so at a given t/T two demos are at different places along
   the path; a GMM on (t/T, x) then cuts corners in the mean and stretches the tube
   along the path. Aligning on the path gives sharper tubes and a mean that follows the
   demonstrated geometry, which is what the rail of eq. (1) is for (the cart's phase is
   driven by the operator's motion through eq. (7), not by the clock). Why arc length
   for the reference: a time phase inherits the bell-shaped speed of a reaching motion,
   so ``|J| = |dx/ds|`` nearly vanishes at s = 0 and 1 and the phase dynamics of eq. (7)
   (``sdot ∝ J^T eps / (J^T J + b_vm)``) barely move the cart off its ends; with arc
   length ``|J|`` stays close to the rail length, as for the spline guides.
5. **GMM per cluster** over (s, x, y, z) with scikit-learn ``GaussianMixture``
   (``covariance_type="full"``, initialised from K equal phase bins: bin means,
   bin covariances and bin fractions). Each demo is subsampled to at most
   ``fit_samples_per_demo`` (100) points spread evenly in *phase* first
   (:func:`phase_subsample`): consecutive samples at 500 Hz carry almost no new
   information, EM cost is linear in the sample count, and even phase spacing keeps the
   slow start and end of a reach from piling samples onto one phase.
   ``reg_covar`` = 1e-6 is added by sklearn to every diagonal entry; on positions it is
   (1 mm)^2, a floor on the tube width well below human repeatability, and on the
   unitless phase it is (0.001)^2, negligible next to the phase-variance floor
   (``PHASE_VAR_FLOOR`` = 4e-4) and to a bin's own variance (~1/(12 K^2)), so no
   standardisation is needed. After EM the phase-variance floor is applied to the
   stored mixture with :func:`pvf_gym.guides.gmr.floor_phase_variance`, so
   ``lib.gmms`` is exactly what GMR conditions. BLAS threads are pinned to 1 with
   threadpoolctl during learning (EM on small matrices ran 12x slower threaded here).
6. **K** (components per guide): if ``n_components`` is None, by leave-one-demo-out
   likelihood: for each candidate K in ``k_candidates`` (3, 4, 5, 6, 8, 10; a coarser
   grid above 6, where the scores are flat) fit on all cluster demos but one and score
   the held-out demo's samples under the GMR tube, mean and covariance
   (:func:`pvf_gym.guides.fitting.held_out_scores`); at most ``max_loo_folds`` (8)
   held-out demos, spread evenly over the cluster, bound the cost (each EM fit costs ~50
   ms in sklearn, mostly per-iteration overhead). The chosen K is the smallest within one
   paired standard error of the best (:func:`pvf_gym.guides.fitting.choose_k`). Why the
   likelihood and not the error of the mean alone: the paper weights the guides by the
   tube (eq. 22), so a K that gets the mean right but blurs the tube where the demos
   agree (a wide tube at the start, where every demo begins at the same place) gives its
   guide weight it has not earned. BIC is not used: consecutive samples are strongly
   correlated, so BIC's independence assumption over-rewards extra components. A
   singleton cluster cannot be cross-validated and gets ``DEFAULT_K`` = 5. Candidates are
   capped at one component per 20 fitting samples (a full 4x4 covariance has 10 free
   parameters).

Diagnostics (labels, silhouettes, chosen K, LOO RMSE per guide in mm, EM convergence)
are in ``lib.metadata["diagnostics"]``.

**Names.** The demos carry no labels, so guides come out as ``guide_0..`` in cluster
order unless ``names`` are given (checked against the cluster count right after
clustering, before the costly EM fits). :func:`names_from_goals` names them after a
scene's goal sites when that is unambiguous (each guide ends nearest a different goal,
within :data:`GOAL_RADIUS_M` = 10 cm of it: more than ten times the 8 mm by which the
shipped guides miss their goals, and under a third of the 32 cm between the shipped
cupboard's two goals); otherwise it says why, and the names stay ``guide_0..``.
:func:`names_from_files` names each cluster after the file-name prefix its demos share
(``high_3.csv`` → ``high``), when that is unambiguous.

**Demos that say their task.** Given ``tasks`` (``pvf guides learn --by-task``), the
demos of each task form its guide and no clustering is done (:func:`task_labels`). The
paper clusters because its demos carry no labels; a demonstrator who says which task they
show makes the grouping exact even where two tasks' routes share most of their way.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from pvf_gym.guides.demos import demos_sha256, validate_demos
from pvf_gym.guides.fitting import (
    DEFAULT_K,
    K_CANDIDATES,
    K_RULE,
    MAX_LOO_FOLDS,
    choose_k,
    dtw_phase,
    fit_gmm,
    held_out_scores,
    loo_folds,
    phase_subsample,
    reference_phase,
)
from pvf_gym.guides.gmr import GMM, PHASE_VAR_FLOOR, floor_phase_variance
from pvf_gym.guides.library import GuideLibrary

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SILHOUETTE_MIN = 0.5
"""Below this best silhouette the demos form one cluster (module docstring, step 3)."""
MAX_AUTO_CLUSTERS = 6
"""Most clusters the silhouette rule tries."""
GOAL_RADIUS_M = 0.10
"""A guide is named after a goal site only when it ends within this distance of it, m."""
_MIN_PER_COMPONENT = 20


def cluster_purity(labels: Sequence[int], true_labels: Sequence[Any]) -> float:
    """Fraction of demos whose cluster's majority true label is their own (1.0 = pure)."""
    labels = np.asarray(labels)
    true = np.asarray(true_labels)
    if labels.shape != true.shape or labels.ndim != 1 or labels.size == 0:
        raise ValueError(
            f"labels {labels.shape} and true_labels {true.shape} must be equal-length 1-D"
        )
    hits = 0
    for c in np.unique(labels):
        _, counts = np.unique(true[labels == c], return_counts=True)
        hits += int(counts.max())
    return hits / labels.size


def resample(demo: FloatArray, n: int) -> FloatArray:
    """Linear resampling of a (T, 3) demo to n points over its normalised time."""
    t = np.linspace(0.0, 1.0, demo.shape[0])
    tu = np.linspace(0.0, 1.0, n)
    return np.ascontiguousarray(np.column_stack([np.interp(tu, t, demo[:, d]) for d in range(3)]))


def dtw_distance_matrix(series: list[FloatArray]) -> tuple[FloatArray, str]:
    """Full symmetric DTW distance matrix (Euclidean inner distance) and the backend name."""
    from dtaidistance import dtw_ndim

    series = [np.ascontiguousarray(s, dtype=np.float64) for s in series]
    try:
        d = dtw_ndim.distance_matrix_fast(series, ndim=3, parallel=False)
        backend = "dtaidistance.dtw_ndim.distance_matrix_fast (C)"
    except Exception as exc:  # dtaidistance raises a bare Exception without its C library
        warnings.warn(
            f"dtaidistance C extension unavailable ({exc}); using the slow pure-Python "
            "dtw_ndim.distance_matrix",
            UserWarning,
            stacklevel=2,
        )
        d = dtw_ndim.distance_matrix(series, ndim=3, use_c=False)
        backend = "dtaidistance.dtw_ndim.distance_matrix (Python)"
    d = np.array(d, dtype=np.float64)
    d = np.minimum(d, d.T)
    np.fill_diagonal(d, 0.0)
    return d, backend


def cluster_demos(
    dist: FloatArray, n_clusters: int | None = None
) -> tuple[IntArray, dict[str, Any]]:
    """Average-linkage clustering of a DTW matrix; labels 0.. ordered by first demo index.

    See step 3 of the module docstring for the automatic rule.
    """
    from sklearn.metrics import silhouette_score

    n = dist.shape[0]
    info: dict[str, Any] = {}
    z = linkage(squareform(dist, checks=False), method="average")
    if n_clusters is not None:
        if not (isinstance(n_clusters, (int, np.integer)) and 1 <= n_clusters <= n):
            raise ValueError(
                f"n_clusters must be an int in 1..{n} (number of demos), got {n_clusters!r}"
            )
        k = int(n_clusters)
        info["cluster_rule"] = "given"
    else:
        scores: dict[str, float] = {}
        for kk in range(2, min(MAX_AUTO_CLUSTERS, n - 1) + 1):
            lab = fcluster(z, kk, criterion="maxclust")
            if np.unique(lab).size < 2:
                continue
            scores[str(kk)] = float(silhouette_score(dist, lab, metric="precomputed"))
        info["silhouette"] = scores
        best_k, best = 1, -np.inf
        for kk_str, sc in scores.items():
            if sc > best + 1e-12:
                best_k, best = int(kk_str), sc
        k = best_k if best >= SILHOUETTE_MIN else 1
        info["cluster_rule"] = (
            f"silhouette (best k in 2..{MAX_AUTO_CLUSTERS}, min {SILHOUETTE_MIN})"
        )
    raw = fcluster(z, k, criterion="maxclust") if k > 1 else np.ones(n, dtype=int)
    order: dict[int, int] = {}
    for lab in raw:
        order.setdefault(int(lab), len(order))
    labels = np.array([order[int(lab)] for lab in raw], dtype=np.int64)
    info["n_clusters"] = len(order)
    return labels, info


def task_labels(tasks: Sequence[str]) -> tuple[IntArray, list[str]]:
    """Cluster labels from the demos' own task labels, and the tasks in label order.

    For demonstrators who say which task they show, as a person teaching a robot does: the
    demos of one task are one guide, however alike two tasks' routes are (routes that share
    most of their way cluster by the demonstrator's habit rather than by the goal). Labels
    are numbered by first appearance, as :func:`cluster_demos` numbers clusters.
    """
    order: dict[str, int] = {}
    for task in tasks:
        if not isinstance(task, str) or not task.strip():
            raise ValueError(f"task labels must be non-empty strings, got {task!r}")
        order.setdefault(task, len(order))
    return np.array([order[t] for t in tasks], dtype=np.int64), list(order)


def learn_library(
    demos: list[FloatArray],
    n_clusters: int | None = None,
    n_components: int | None = None,
    seed: int = 0,
    *,
    reg_covar: float = 1e-6,
    k_candidates: Sequence[int] = K_CANDIDATES,
    max_loo_folds: int = MAX_LOO_FOLDS,
    fit_samples_per_demo: int = 100,
    dtw_samples: int = 100,
    phase_var_floor: float = PHASE_VAR_FLOOR,
    phase: str = "arclength",
    names: Sequence[str] | None = None,
    tasks: Sequence[str] | None = None,
) -> tuple[GuideLibrary, IntArray]:
    """Cluster demos into tasks and learn one GMR guide per cluster (module docstring).

    Args:
        demos: list of (T_j, 3) wrist positions (m) at a constant rate; lengths may differ.
        n_clusters: number of guides; None chooses it by the silhouette rule.
        n_components: components per guide; None chooses K by leave-one-demo-out
            likelihood (module docstring, point 6).
        seed: seeds EM (``random_state``); the whole pipeline is deterministic for it.
        reg_covar: sklearn's diagonal regulariser, m^2 on positions (see docstring).
        k_candidates: K values tried by the LOO rule.
        max_loo_folds: at most this many held-out demos per cluster and K.
        fit_samples_per_demo: each demo is subsampled to at most this many points for EM.
        dtw_samples: points per demo for the clustering DTW distances.
        phase_var_floor: GMR phase-variance floor stored with the library.
        phase: how the medoid reference is parameterised, ``"arclength"`` (default) or
            ``"time"``; every demo then inherits it through its DTW path.
        names: one name per cluster, in cluster order; None gives ``guide_0..``. A count
            that differs from the number of clusters raises :class:`ClusterNamesError` (a
            ValueError) right after clustering, before EM runs.
        tasks: one task label per demo: then each task's demos are one guide, named after
            the task (:func:`task_labels`), and no clustering is done; ``n_clusters`` and
            ``names`` must then be None.

    Returns:
        ``(library, labels)``: guides named ``names`` (or ``guide_0..``) in cluster order
        and the cluster label of each demo, shape (n_demos,).
    """
    from threadpoolctl import threadpool_limits

    demos = validate_demos(demos, "learn_library")
    if tasks is not None:
        if n_clusters is not None or names is not None:
            raise ValueError("learn_library: give tasks, or n_clusters and names, not both")
        if len(tasks) != len(demos):
            raise ValueError(f"learn_library: {len(tasks)} task labels for {len(demos)} demos")
    if len(demos) < 2:
        raise ValueError(f"learn_library: need >= 2 demos, got {len(demos)}")
    if n_components is not None and not (
        isinstance(n_components, (int, np.integer)) and n_components >= 1
    ):
        raise ValueError(f"n_components must be a positive int or None, got {n_components!r}")
    cands = sorted({int(k) for k in k_candidates})
    if not cands or cands[0] < 1:
        raise ValueError(f"k_candidates must be positive ints, got {list(k_candidates)}")
    reference_phase(demos[0], phase)  # validates the mode before any heavy work
    if not (reg_covar > 0 and math.isfinite(reg_covar)):
        raise ValueError(f"reg_covar must be finite and > 0, got {reg_covar!r}")

    with threadpool_limits(limits=1):
        dist, backend = dtw_distance_matrix([resample(d, dtw_samples) for d in demos])
        if tasks is None:
            labels, cluster_info = cluster_demos(dist, n_clusters)
        else:
            labels, names = task_labels(tasks)
            cluster_info = {"cluster_rule": "the demos' task labels", "n_clusters": len(names)}
        if names is not None:
            _check_cluster_names(names, labels)
        gmms: list[GMM] = []
        guide_diag: list[dict[str, Any]] = []
        for c in range(int(labels.max()) + 1):
            members = [int(i) for i in np.nonzero(labels == c)[0]]
            sub = dist[np.ix_(members, members)]
            ref = members[int(np.argmin(sub.sum(axis=1)))]
            ref_ph = reference_phase(demos[ref], phase)
            phases, positions = [], []
            for i in members:
                ph = dtw_phase(demos[ref], demos[i], ref_ph)
                keep = phase_subsample(ph, fit_samples_per_demo)
                phases.append(ph[keep])
                positions.append(demos[i][keep])
            n_pts = sum(p.shape[0] for p in phases)
            k_cap = max(1, n_pts // _MIN_PER_COMPONENT)
            diag: dict[str, Any] = {"demos": members, "reference_demo": ref}
            loo: dict[str, float] = {}
            loo_ll: dict[int, FloatArray] = {}
            if len(members) >= 2:
                n_m = len(members)
                folds = loo_folds(n_m, max_loo_folds)
                tried = (
                    [n_components]
                    if n_components is not None
                    else [k for k in cands if k <= k_cap] or [min(cands[0], k_cap)]
                )
                for k in tried:
                    ll, rmse = held_out_scores(
                        phases, positions, int(k), folds, reg_covar, seed, phase_var_floor
                    )
                    loo_ll[int(k)] = ll
                    loo[str(k)] = 1e3 * float(np.mean(rmse))
            if n_components is not None:
                k_sel, rule = int(n_components), "given"
            elif loo_ll:
                k_sel, rule = choose_k(loo_ll), K_RULE
            else:
                k_sel, rule = min(DEFAULT_K, k_cap), "default (singleton cluster)"
            gmm, converged = fit_gmm(phases, positions, k_sel, reg_covar, seed)
            gmms.append(floor_phase_variance(gmm, phase_var_floor))
            diag.update(
                n_components=k_sel,
                k_rule=rule,
                loo_rmse_mm=loo,
                loo_rmse_mm_chosen=loo.get(str(k_sel)),
                loo_log_likelihood={str(k): [float(v) for v in ll] for k, ll in loo_ll.items()},
                em_converged=converged,
            )
            guide_diag.append(diag)

    import dtaidistance
    import sklearn

    from pvf_gym import __version__

    names = list(names) if names is not None else [f"guide_{c}" for c in range(len(gmms))]
    metadata: dict[str, Any] = {
        "learning": {
            "n_clusters": n_clusters,
            "n_components": n_components,
            "seed": seed,
            "reg_covar": reg_covar,
            "k_candidates": cands,
            "max_loo_folds": max_loo_folds,
            "fit_samples_per_demo": fit_samples_per_demo,
            "dtw_samples": dtw_samples,
            "phase": f"DTW-aligned against the cluster medoid, medoid parameterised by {phase}",
            "phase_mode": phase,
            "linkage": "average",
            "dtw_backend": backend,
        },
        "demos_sha256": demos_sha256(demos),
        "n_demos": len(demos),
        "created": {
            "utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "pvf_gym": __version__,
            "numpy": np.__version__,
            "scikit-learn": sklearn.__version__,
            "dtaidistance": dtaidistance.__version__,
        },
        "diagnostics": {
            "labels": labels.tolist(),
            **cluster_info,
            "guides": guide_diag,
        },
    }
    return GuideLibrary(gmms, names, metadata, phase_var_floor), labels


def demo_phases(demos: Sequence[FloatArray], library: GuideLibrary) -> list[FloatArray]:
    """The phase the model gave every sample of every demo it was learned from.

    Recomputed as :func:`learn_library` did: each demo's DTW alignment (:func:`dtw_phase`)
    to its cluster's reference demo (the medoid, ``diagnostics["guides"][c]
    ["reference_demo"]``), parameterised by the library's phase mode. Plotting demos on this
    phase shows them as the model saw them; on normalised time a reach with a bell-shaped
    speed looks S-shaped beside a straight-ramp guide mean, a poor fit that is not one.
    """
    learning = library.metadata.get("learning", {})
    mode = learning.get("phase_mode") or str(learning.get("phase", "arclength")).split()[-1]
    guides = library.metadata["diagnostics"]["guides"]
    phases: list[FloatArray | None] = [None] * len(demos)
    for guide in guides:
        ref = np.asarray(demos[guide["reference_demo"]], dtype=np.float64)
        ref_phase = reference_phase(ref, mode)
        for i in guide["demos"]:
            phases[i] = dtw_phase(ref, np.asarray(demos[i], dtype=np.float64), ref_phase)
    missing = [i for i, ph in enumerate(phases) if ph is None]
    if missing:
        raise ValueError(
            f"demo_phases: demos {missing} are in no cluster of the library; pass the demos "
            "the library was learned from"
        )
    return [ph for ph in phases if ph is not None]


class ClusterNamesError(ValueError):
    """The names given to :func:`learn_library` do not fit the clusters the demos form."""


def _check_cluster_names(names: Sequence[str], labels: IntArray) -> None:
    """One distinct, non-empty name per cluster, else a ClusterNamesError with the sizes."""
    names = list(names)
    sizes = np.bincount(labels).tolist()
    if len(names) != len(sizes):
        raise ClusterNamesError(
            f"{len(names)} names ({','.join(names)}) for {len(sizes)} clusters of "
            f"{', '.join(map(str, sizes))} demos; give exactly {len(sizes)}, in cluster order"
        )
    if not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise ClusterNamesError(f"names must be distinct non-empty strings, got {names!r}")


def names_from_goals(
    library: GuideLibrary, goals: dict[str, FloatArray], max_distance: float = GOAL_RADIUS_M
) -> tuple[list[str], str | None]:
    """Names after the goal nearest each guide's end point (s = 1), or why there are none.

    Returns ``(names, None)`` when every guide ends within ``max_distance`` (m) of its
    nearest goal and no two share one; otherwise ``(["guide_0", ...], reason)``, the
    reason one sentence for the user. Ambiguity is not an error: a user's own task has no
    goals in the shipped scene, and two guides named after one goal would make the env's
    "single" mode and reference path pick one of them at random.
    """
    fallback = [f"guide_{i}" for i in range(len(library))]
    if not goals:
        return fallback, "the scene has no goal_<task> sites"
    ends, _, _ = library.evaluate(np.ones(len(library)))
    tasks = list(goals)
    points = np.array([goals[t] for t in tasks], dtype=np.float64).reshape(-1, 3)
    chosen: dict[str, int] = {}
    names: list[str] = []
    for i, end in enumerate(ends):
        dist = np.linalg.norm(points - end, axis=1)
        nearest = int(np.argmin(dist))
        task = tasks[nearest]
        if dist[nearest] > max_distance:
            return fallback, (
                f"guide {i} ends {dist[nearest]:.2f} m from its nearest goal {task!r}, "
                f"more than {max_distance:g} m"
            )
        if task in chosen:
            return fallback, f"guides {chosen[task]} and {i} both end nearest the goal {task!r}"
        chosen[task] = i
        names.append(task)
    return names, None


FILE_NUMBER = re.compile(r"[_\-. ]*\d+$")
"""A trailing demo number and its separator: ``high_3``, ``high-03``, ``high 3``, ``high3``."""


def file_prefix(name: str | os.PathLike[str]) -> str:
    """The task a demo file names: its stem without the trailing number (``high_3.csv`` →
    ``high``); a stem without a number is its own prefix."""
    return FILE_NUMBER.sub("", Path(name).stem)


def names_from_files(
    files: Sequence[str | os.PathLike[str]] | None, labels: Sequence[int]
) -> tuple[list[str], str | None]:
    """Names after the demos' file names, one per cluster, or why there are none.

    A cluster is named by the :func:`file_prefix` its demos' files share. Returns
    ``(names, None)`` when every cluster's files share one prefix, no two clusters share
    one, and each is a usable name (non-empty, no whitespace); otherwise
    ``(["guide_0", ...], reason)``, the reason one sentence for the user. Unlike
    ``--names`` this needs no first run to learn the cluster order.
    """
    n = int(max(labels)) + 1 if len(labels) else 0
    fallback = [f"guide_{c}" for c in range(n)]
    if files is None:
        return fallback, "the demos come from an .npz set, not from named files"
    names: list[str] = []
    for c in range(n):
        members = [Path(files[i]).name for i, lab in enumerate(labels) if lab == c]
        prefixes = sorted({file_prefix(f) for f in members})
        if len(prefixes) != 1:
            return fallback, f"cluster {c} mixes the file-name prefixes {', '.join(map(repr, prefixes))}"
        name = prefixes[0]
        if not name or any(ch.isspace() for ch in name):
            return fallback, f"cluster {c}'s files ({members[0]}, ...) give no usable name {name!r}"
        if name in names:
            return fallback, (f"clusters {names.index(name)} and {c} share the file-name "
                              f"prefix {name!r}")  # fmt: skip
        names.append(name)
    return names, None


def name_by_endpoints(
    library: GuideLibrary, goals: dict[str, FloatArray], max_distance: float = GOAL_RADIUS_M
) -> GuideLibrary:
    """The library with its guides named after their goals, or ``guide_0..`` if ambiguous.

    See :func:`names_from_goals`, which also says why naming failed. This used to raise on
    two guides ending at one goal; it now falls back, so learning a user's own task with
    more guides than the scene has goals still gives a library.
    """
    names, _ = names_from_goals(library, goals, max_distance)
    return library.with_names(names)
