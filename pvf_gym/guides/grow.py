"""A library that grows one demonstration at a time (Raiola et al., Autonomous Robots 2018).

The batch pipeline (:mod:`pvf_gym.guides.learn`) needs every demonstration at once. A
robot taught over days needs the opposite: a library that takes each new demonstration,
decides whether it shows a task the library already has, and either refines that guide or
adds a new one. This is the rule of the authors' public code (``MechanismManager::ClusterVm``
in github.com/graiola/virtual-fixtures), with the paper's Gaussian guide weights kept (their
code weighted guides by ``exp(-150 d)``; here only the library changes, not the controller).

For each new demo, in order:

1. **Its own model.** The demo is phase-parameterised by its arc length
   (:func:`pvf_gym.guides.fitting.reference_phase`), subsampled evenly in that phase
   (``fit_samples_per_demo``, 100) and a temporary GMM over (s, x, y, z) is fitted to it
   with the batch pipeline's EM (:func:`pvf_gym.guides.fitting.fit_gmm`, phase-bin
   initialisation, K = :data:`~pvf_gym.guides.fitting.DEFAULT_K` as for a singleton
   cluster, or ``n_components``).
2. **Relative likelihoods.** For each existing guide i the demo is aligned by DTW to the
   guide's prediction (its GMR mean at :data:`REFERENCE_SAMPLES` phases), which gives
   each sample a phase s_j in guide i's frame (:func:`pvf_gym.guides.fitting.dtw_phase`).
   The likelihood of a model is the **mean per-sample log density of the positions under
   the model's GMR tube**, ``mean_j log N(x_j; mu(s_j), Sigma(s_j) + r^2 I)``, on the same
   samples for every model (those of step 1) at the phases that model gives them: the
   demo's own arc length for its own model, s_j for guide i. ``mu`` and ``Sigma`` are
   exactly what the controller uses (eq. 1 and eq. 22), so a guide is judged as the
   controller will see it. The relative likelihood is
   ``rel_i = min(1, exp(mean log-lik under guide i - mean log-lik under the demo's own
   model))``, the geometric-mean per-sample likelihood ratio; the mean (not the sum)
   makes it independent of the demo's length and sampling rate. It is clipped at 1: a
   guide cannot explain a demo better than "as well as the demo itself".
3. **Decision.** If ``max_i rel_i < merge_threshold`` (0.3, the reference code's value)
   the demo **creates** a guide: its temporary model, named ``new_names``' next entry or
   the next free ``guide_<k>``. Otherwise it **updates** the most likely guide: its
   samples, subsampled evenly in the DTW phase of step 2, join that guide's training
   data and the guide is refitted with the same EM. 0 merges everything; 1 never merges
   (as in the reference code, which skips the test at 1).

**Why r, the repeatability (``repeatability``, 2.5 cm).** A model fitted to one demo has a
tube as narrow as that demo's own deviation from a K-piece fit, about 1 mm. Without r,
any other demo of the same task, 1-2 cm away, scores e^-10 or less against the first
guide and every demo creates a guide. Convolving every tube (the demo's own and the
guides') with an isotropic Gaussian of s.d. r says that positions closer than about r are
the same motion: against a guide much narrower than r, the threshold 0.3 means an RMS
distance of sqrt(2 ln(1/0.3)) r ≈ 1.55 r ≈ 4 cm from its rail. Measured on the shipped
demos (10 shuffled orders): demos of one shelf lie 7-20 mm RMS from each other and score
0.53-1 under their shelf's guide, even when it holds a single demo; under the other
shelf's guide they score below 1e-16 (2 cm gave 0.37 and 1e-24: too close to 0.3). r only
enters the decision; guides store their fitted tubes.

**K of a refitted guide.** The batch rule (:func:`~pvf_gym.guides.fitting.choose_k`): the
smallest K in :data:`~pvf_gym.guides.fitting.K_CANDIDATES` whose leave-one-demo-out
log-likelihood (at most ``max_loo_folds`` held-out demos, spread evenly) is within one
paired standard error of the best, capped at one component per 20 samples; a single demo
gets ``DEFAULT_K``. It is re-chosen whenever a guide's demo count reaches a power of two (2, 4, 8, 16, ...) and kept in
between: the rule costs up to 24 EM fits, the optimum moves little with one more demo,
and this keeps a library of n demos at O(log n) selections per guide. ``n_components``
fixes K instead.

**The data behind a guide** is kept in the library (:class:`TrainingDemo`, saved in the
``.npz`` as optional arrays, see :mod:`pvf_gym.guides.library`): each demo's subsampled
(phase, position) samples, already aligned to the guide's frame when they were added.
Refitting from stored samples is exact, simpler and more robust than incremental EM (the
reference code's ``trainIncremental``), which drifts with the order of the demos. Stored
samples are not re-aligned when the guide changes: the frame is anchored by the guide's
first demo's arc length and carried to each new demo by DTW against the current mean.
A guide with no stored demos (a library from ``pvf guides learn``, which keeps none) is
**replayed** before its first update: as many pseudo-demos as it was learned from (from
its ``diagnostics``, else :data:`DEFAULT_REPLAY_DEMOS`), each of ``fit_samples_per_demo``
samples drawn from its own mixture (phase kept in [0, 1]), stand in for its data; such a
guide keeps its K, since leave-one-out over drawn samples does not measure reproduction.

Everything is deterministic for ``seed`` (EM's ``random_state``; replay draws from
``numpy.random.default_rng([seed, guide index])``), and adding demos in one call or one
call at a time gives identical arrays.
"""

from __future__ import annotations

import copy
import datetime as _dt
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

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
    mean_log_likelihood,
    phase_subsample,
    reference_phase,
)
from pvf_gym.guides.gmr import GMM, PHASE_VAR_FLOOR, floor_phase_variance, gmr_reference
from pvf_gym.guides.library import GuideLibrary, TrainingDemo

FloatArray = NDArray[np.float64]

MERGE_THRESHOLD = 0.3
"""Default merge threshold (the reference code's ``merge_th_``)."""
REPEATABILITY = 0.025
"""Default s.d. (m) of the isotropic Gaussian every tube is widened by for the decision."""
REFERENCE_SAMPLES = 200
"""Phases at which a guide's mean is sampled as the DTW reference of a new demo."""
DEFAULT_REPLAY_DEMOS = 5
"""Pseudo-demos replayed for a guide with no stored demos and no recorded demo count."""
_MIN_PER_COMPONENT = 20


@dataclass(frozen=True)
class DemoReport:
    """What :func:`grow_library` did with one demo.

    Attributes:
        index: position of the demo in the call's ``demos``.
        action: ``"created"`` or ``"updated"``.
        guide: name of the guide created or updated.
        relative_likelihoods: rel_i under each guide that existed before this demo, by
            name (empty for the first guide of an empty library).
        merge_threshold: the threshold the decision used.
        n_components: K of that guide afterwards.
        n_demos: demos behind that guide afterwards (replayed pseudo-demos included).
        k_rule: how K was chosen (``"given"``, ``"kept"``, the LOO rule, ...).
    """

    index: int
    action: str
    guide: str
    relative_likelihoods: dict[str, float]
    merge_threshold: float
    n_components: int
    n_demos: int
    k_rule: str

    def describe(self, label: str | None = None) -> str:
        """One line for the user, e.g. ``demo 3: updated guide 'upper' (relative ...)``."""
        head = label if label is not None else f"demo {self.index}"
        rels = sorted(self.relative_likelihoods.items(), key=lambda kv: -kv[1])
        thr = f"{self.merge_threshold:g}"
        if self.action == "created":
            if not rels:
                why = "first guide"
            else:
                best = f"best relative likelihood {rels[0][1]:.3g} under {rels[0][0]!r}"
                why = (
                    f"threshold 1 never merges; {best}"
                    if self.merge_threshold >= 1.0
                    else f"{best} < threshold {thr}"
                )
            return f"{head}: created guide {self.guide!r} ({why}); K = {self.n_components}"
        others = "".join(f"; {name!r} {value:.3g}" for name, value in rels if name != self.guide)
        rel = self.relative_likelihoods[self.guide]
        return (
            f"{head}: updated guide {self.guide!r} (relative likelihood {rel:.3g} >= threshold "
            f"{thr}{others}); K = {self.n_components}, {self.n_demos} demos"
        )

    def as_json(self) -> dict[str, Any]:
        """JSON-serialisable form, kept in the library's ``metadata["growth"]["events"]``."""
        return {
            "index": self.index,
            "action": self.action,
            "guide": self.guide,
            "relative_likelihoods": dict(self.relative_likelihoods),
            "merge_threshold": self.merge_threshold,
            "n_components": self.n_components,
            "n_demos": self.n_demos,
            "k_rule": self.k_rule,
        }


@dataclass(frozen=True)
class _Settings:
    """The options of one :func:`grow_library` call, checked once."""

    merge_threshold: float
    seed: int
    n_components: int | None
    repeatability: float
    fit_samples_per_demo: int
    reg_covar: float
    k_candidates: tuple[int, ...]
    max_loo_folds: int
    phase_var_floor: float


@dataclass
class _Guide:
    """A guide while the library grows: name, floored mixture, training demos."""

    name: str
    gmm: GMM
    training: list[TrainingDemo]
    index: int


def grow_library(
    demos: Sequence[FloatArray],
    library: GuideLibrary | None = None,
    merge_threshold: float = MERGE_THRESHOLD,
    seed: int = 0,
    *,
    new_names: Sequence[str] = (),
    n_components: int | None = None,
    repeatability: float = REPEATABILITY,
    fit_samples_per_demo: int = 100,
    reg_covar: float = 1e-6,
    k_candidates: Sequence[int] = K_CANDIDATES,
    max_loo_folds: int = MAX_LOO_FOLDS,
    phase_var_floor: float | None = None,
) -> tuple[GuideLibrary, list[DemoReport]]:
    """Add demos one at a time: each updates its most likely guide or creates one.

    Args:
        demos: (T_j, 3) wrist positions (m), T_j >= 10, in the order they arrive.
        library: the library to grow; None starts an empty one (the first demo then
            creates the first guide). Not modified.
        merge_threshold: in [0, 1]; a demo whose best relative likelihood is below it
            creates a guide (0 merges everything, 1 never merges).
        seed: seeds EM and the replay of guides without stored demos.
        new_names: names for the guides this call creates, in order of creation; after
            them, the next free ``guide_<k>`` (k from the guide count up).
        n_components: fixes K of every created or refitted guide; None uses the batch
            rule (module docstring).
        repeatability: r (m) of the decision's likelihood (module docstring), >= 0.
        fit_samples_per_demo: samples kept per demo, evenly spaced in phase (>= 2).
        reg_covar: EM's diagonal regulariser (m^2 on positions), as in ``learn_library``.
        k_candidates: K values of the leave-one-demo-out rule.
        max_loo_folds: at most this many held-out demos per K.
        phase_var_floor: GMR floor of an empty library's guides (default
            :data:`~pvf_gym.guides.gmr.PHASE_VAR_FLOOR`); a library keeps its own.

    Returns:
        ``(new library, one DemoReport per demo)``.

    Raises:
        ValueError: a bad demo (naming it), threshold or option, or a name in
            ``new_names`` that is taken.
    """
    from threadpoolctl import threadpool_limits

    settings = _check_settings(
        library,
        merge_threshold,
        seed,
        n_components,
        repeatability,
        fit_samples_per_demo,
        reg_covar,
        k_candidates,
        max_loo_folds,
        phase_var_floor,
    )
    arrays = validate_demos(list(demos), "grow_library")
    names_left = _check_new_names(new_names, library)
    guides: list[_Guide] = []
    if library is not None:
        guides = [
            _Guide(name, gmm, list(train), i)
            for i, (name, gmm, train) in enumerate(
                zip(library.names, library.gmms, library.training, strict=True)
            )
        ]
    reports: list[DemoReport] = []
    with threadpool_limits(limits=1):
        for index, demo in enumerate(arrays):
            reports.append(_add_one(index, demo, guides, names_left, library, settings))
    return _build_library(library, guides, reports, arrays, settings), reports


def relative_likelihoods(
    demo: FloatArray,
    library: GuideLibrary,
    *,
    n_components: int | None = None,
    repeatability: float = REPEATABILITY,
    fit_samples_per_demo: int = 100,
    reg_covar: float = 1e-6,
    seed: int = 0,
) -> dict[str, float]:
    """rel_i of one demo under each guide of ``library``, by name (module docstring, step 2)."""
    (demo,) = validate_demos([demo], "relative_likelihoods")
    settings = _check_settings(
        library,
        MERGE_THRESHOLD,
        seed,
        n_components,
        repeatability,
        fit_samples_per_demo,
        reg_covar,
        K_CANDIDATES,
        MAX_LOO_FOLDS,
        None,
    )
    guides = [
        _Guide(n, g, [], i)
        for i, (n, g) in enumerate(zip(library.names, library.gmms, strict=True))
    ]
    _, _, rels, _ = _score(demo, guides, settings)
    return {g.name: float(r) for g, r in zip(guides, rels, strict=True)}


def _check_settings(
    library: GuideLibrary | None,
    merge_threshold: float,
    seed: int,
    n_components: int | None,
    repeatability: float,
    fit_samples_per_demo: int,
    reg_covar: float,
    k_candidates: Sequence[int],
    max_loo_folds: int,
    phase_var_floor: float | None,
) -> _Settings:
    """Check every option before any work; errors name the option and the valid range."""
    if isinstance(merge_threshold, bool) or not isinstance(
        merge_threshold, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"merge_threshold must be a number in [0, 1], got {merge_threshold!r}")
    if not (0.0 <= float(merge_threshold) <= 1.0):
        raise ValueError(f"merge_threshold must lie in [0, 1], got {merge_threshold!r}")
    if n_components is not None and not (
        isinstance(n_components, (int, np.integer))
        and not isinstance(n_components, bool)
        and n_components >= 1
    ):
        raise ValueError(f"n_components must be a positive int or None, got {n_components!r}")
    if not (math.isfinite(repeatability) and repeatability >= 0.0):
        raise ValueError(f"repeatability must be finite and >= 0 m, got {repeatability!r}")
    if not (isinstance(fit_samples_per_demo, (int, np.integer)) and fit_samples_per_demo >= 2):
        raise ValueError(f"fit_samples_per_demo must be an int >= 2, got {fit_samples_per_demo!r}")
    if not (math.isfinite(reg_covar) and reg_covar > 0.0):
        raise ValueError(f"reg_covar must be finite and > 0, got {reg_covar!r}")
    cands = tuple(sorted({int(k) for k in k_candidates}))
    if not cands or cands[0] < 1:
        raise ValueError(f"k_candidates must be positive ints, got {list(k_candidates)}")
    if not (isinstance(max_loo_folds, (int, np.integer)) and max_loo_folds >= 1):
        raise ValueError(f"max_loo_folds must be an int >= 1, got {max_loo_folds!r}")
    if library is not None:
        if phase_var_floor is not None and phase_var_floor != library.phase_var_floor:
            raise ValueError(
                f"phase_var_floor {phase_var_floor!r} differs from the library's "
                f"{library.phase_var_floor!r}; a library keeps its own floor"
            )
        floor = library.phase_var_floor
    else:
        floor = PHASE_VAR_FLOOR if phase_var_floor is None else float(phase_var_floor)
        if not (math.isfinite(floor) and floor >= 0.0):
            raise ValueError(f"phase_var_floor must be finite and >= 0, got {phase_var_floor!r}")
    return _Settings(
        merge_threshold=float(merge_threshold),
        seed=int(seed),
        n_components=None if n_components is None else int(n_components),
        repeatability=float(repeatability),
        fit_samples_per_demo=int(fit_samples_per_demo),
        reg_covar=float(reg_covar),
        k_candidates=cands,
        max_loo_folds=int(max_loo_folds),
        phase_var_floor=floor,
    )


def _check_new_names(new_names: Sequence[str], library: GuideLibrary | None) -> list[str]:
    """Names must be non-empty strings, distinct, and not taken in the library."""
    names = list(new_names)
    if isinstance(new_names, str) or not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"new_names must be a sequence of non-empty strings, got {new_names!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"new_names must be distinct, got {names!r}")
    taken = [n for n in names if library is not None and n in library.names]
    if taken:
        raise ValueError(f"new_names {taken!r} are already guides of the library")
    return names


def _own_model(demo: FloatArray, settings: _Settings) -> tuple[GMM, FloatArray, FloatArray]:
    """The demo's temporary model on its arc-length phase, its phases and sample indices."""
    phase = reference_phase(demo, "arclength")
    keep = phase_subsample(phase, settings.fit_samples_per_demo)
    k_cap = max(1, keep.size // _MIN_PER_COMPONENT)
    k = settings.n_components if settings.n_components is not None else DEFAULT_K
    gmm, _ = fit_gmm([phase[keep]], [demo[keep]], min(k, k_cap), settings.reg_covar, settings.seed)
    return floor_phase_variance(gmm, settings.phase_var_floor), phase, keep


def _score(
    demo: FloatArray, guides: list[_Guide], settings: _Settings
) -> tuple[TrainingDemo, GMM, FloatArray, list[FloatArray]]:
    """Own samples and model, rel_i per guide (clipped at 1), DTW phase in each guide."""
    own, phase, keep = _own_model(demo, settings)
    samples = demo[keep]
    r, floor = settings.repeatability, settings.phase_var_floor
    own_ll = mean_log_likelihood(own, phase[keep], samples, r, floor)
    grid = np.linspace(0.0, 1.0, REFERENCE_SAMPLES)
    rels = np.empty(len(guides))
    aligned: list[FloatArray] = []
    for i, guide in enumerate(guides):
        reference, _, _ = gmr_reference(guide.gmm, grid, floor)
        ph = dtw_phase(np.ascontiguousarray(reference), demo, grid)
        aligned.append(ph)
        log_rel = mean_log_likelihood(guide.gmm, ph[keep], samples, r, floor) - own_ll
        rels[i] = math.exp(min(0.0, log_rel))
    return TrainingDemo(phase[keep], samples), own, rels, aligned


def _add_one(
    index: int,
    demo: FloatArray,
    guides: list[_Guide],
    names_left: list[str],
    library: GuideLibrary | None,
    settings: _Settings,
) -> DemoReport:
    """Score one demo, then create or update a guide in ``guides`` (in place)."""
    own_samples, own, rels, aligned = _score(demo, guides, settings)
    rel_by_name = {g.name: float(v) for g, v in zip(guides, rels, strict=True)}
    best = int(np.argmax(rels)) if guides else -1
    merge = bool(guides) and settings.merge_threshold < 1.0
    merge = merge and rels[best] >= settings.merge_threshold
    if not merge:
        taken = {g.name for g in guides}
        name = names_left.pop(0) if names_left else _next_free_name(taken, len(guides))
        rule = "given" if settings.n_components is not None else "default (single demo)"
        guides.append(_Guide(name, own, [own_samples], len(guides)))
        return DemoReport(
            index, "created", name, rel_by_name, settings.merge_threshold,
            own.n_components, 1, rule,
        )  # fmt: skip
    guide = guides[best]
    ph = aligned[best]
    keep = phase_subsample(ph, settings.fit_samples_per_demo)
    if not guide.training:
        guide.training = _replay(guide, _known_demo_count(library, guide), settings)
    guide.training.append(TrainingDemo(ph[keep], demo[keep]))
    k, rule = _choose_k(guide, settings)
    gmm, _ = fit_gmm(
        [d.phases for d in guide.training],
        [d.positions for d in guide.training],
        k,
        settings.reg_covar,
        settings.seed,
    )
    guide.gmm = floor_phase_variance(gmm, settings.phase_var_floor)
    return DemoReport(
        index, "updated", guide.name, rel_by_name, settings.merge_threshold,
        k, len(guide.training), rule,
    )  # fmt: skip


def _next_free_name(taken: set[str], start: int) -> str:
    """``guide_<k>`` for the smallest k >= start that no guide uses."""
    k = start
    while f"guide_{k}" in taken:
        k += 1
    return f"guide_{k}"


def _known_demo_count(library: GuideLibrary | None, guide: _Guide) -> int:
    """Demos a stored guide was learned from, from ``learn_library``'s diagnostics."""
    if library is None or guide.index >= len(library):
        return DEFAULT_REPLAY_DEMOS
    try:
        entry = library.metadata["diagnostics"]["guides"][guide.index]
        count = len(entry["demos"])
    except (KeyError, IndexError, TypeError):
        return DEFAULT_REPLAY_DEMOS
    return count if count >= 1 else DEFAULT_REPLAY_DEMOS


def _replay(guide: _Guide, n_demos: int, settings: _Settings) -> list[TrainingDemo]:
    """Pseudo-demos drawn from a guide's own mixture, phases kept in [0, 1]."""
    rng = np.random.default_rng([settings.seed, guide.index])
    gmm = guide.gmm
    chol = np.linalg.cholesky(gmm.covariances)
    need = n_demos * settings.fit_samples_per_demo
    kept: list[FloatArray] = []
    have = 0
    while have < need:
        comp = rng.choice(gmm.n_components, size=2 * need, p=gmm.priors)
        z = rng.standard_normal((2 * need, 4))
        x = gmm.means[comp] + np.einsum("nij,nj->ni", chol[comp], z)
        x = x[(x[:, 0] >= 0.0) & (x[:, 0] <= 1.0)]
        kept.append(x)
        have += x.shape[0]
    samples = np.concatenate(kept)[:need]
    out = []
    for part in np.split(samples, n_demos):
        part = part[np.argsort(part[:, 0], kind="stable")]
        out.append(TrainingDemo(part[:, 0], part[:, 1:], replayed=True))
    return out


def _choose_k(guide: _Guide, settings: _Settings) -> tuple[int, str]:
    """K of a refitted guide: given, kept, or the batch LOO rule at power-of-two counts."""
    if settings.n_components is not None:
        return settings.n_components, "given"
    current = guide.gmm.n_components
    n = len(guide.training)
    if any(d.replayed for d in guide.training):
        return current, "kept (guide replayed from its mixture)"
    if n & (n - 1):
        return current, "kept (re-chosen when the demo count reaches a power of two)"
    n_pts = sum(d.phases.shape[0] for d in guide.training)
    k_cap = max(1, n_pts // _MIN_PER_COMPONENT)
    tried = [k for k in settings.k_candidates if k <= k_cap] or [
        min(settings.k_candidates[0], k_cap)
    ]
    folds = loo_folds(n, settings.max_loo_folds)
    loo = {
        k: held_out_scores(
            [d.phases for d in guide.training],
            [d.positions for d in guide.training],
            k, folds, settings.reg_covar, settings.seed, settings.phase_var_floor,
        )[0]
        for k in tried
    }  # fmt: skip
    return choose_k(loo), K_RULE


def loo_rmse(
    training: Sequence[TrainingDemo],
    k: int,
    folds: Sequence[int],
    reg_covar: float = 1e-6,
    seed: int = 0,
    phase_var_floor: float = PHASE_VAR_FLOOR,
) -> float:
    """Mean over held-out demos ``folds`` of the position RMSE (m) of the GMR mean fitted on
    the others at K = ``k``: the batch pipeline's reported error, on a guide's stored demos."""
    _, rmse = held_out_scores(
        [d.phases for d in training], [d.positions for d in training], k, folds,
        reg_covar, seed, phase_var_floor,
    )  # fmt: skip
    return float(np.mean(rmse))


def _build_library(
    library: GuideLibrary | None,
    guides: list[_Guide],
    reports: list[DemoReport],
    demos: list[FloatArray],
    settings: _Settings,
) -> GuideLibrary:
    """The grown library, its metadata recording the settings and every decision."""
    meta: dict[str, Any] = copy.deepcopy(library.metadata) if library is not None else {}
    growth = meta.setdefault("growth", {})
    growth["settings"] = {
        "merge_threshold": settings.merge_threshold,
        "seed": settings.seed,
        "n_components": settings.n_components,
        "repeatability_m": settings.repeatability,
        "fit_samples_per_demo": settings.fit_samples_per_demo,
        "reg_covar": settings.reg_covar,
        "k_candidates": list(settings.k_candidates),
        "max_loo_folds": settings.max_loo_folds,
        "reference_samples": REFERENCE_SAMPLES,
        "rule": "Raiola et al. 2018: create a guide if max relative likelihood < threshold",
    }
    events = list(growth.get("events", []))
    for report, demo in zip(reports, demos, strict=True):
        events.append({**report.as_json(), "demo_sha256": demos_sha256([demo])})
    growth["events"] = events
    if "created" not in meta:
        from pvf_gym import __version__

        meta["created"] = {
            "utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "pvf_gym": __version__,
            "numpy": np.__version__,
        }
    return GuideLibrary(
        [g.gmm for g in guides],
        [g.name for g in guides],
        meta,
        settings.phase_var_floor,
        [g.training for g in guides],
    )
