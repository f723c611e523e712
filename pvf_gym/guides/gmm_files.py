"""Guides from Gaussian mixtures learned elsewhere: the authors' text format and an NPZ layout.

``pvf guides import`` turns each file into one guide of a :class:`GuideLibrary`, with no
demos sampled: the library's GMR conditions the file's own mixture (with the library's
phase-variance floor, :data:`pvf_gym.guides.gmr.PHASE_VAR_FLOOR`, which changes nothing for
components wider than it).

``graiola`` is the text format of the paper's authors (Raiola et al., their public C++ code,
``graiola/virtual-fixtures``, ``mechanism_manager/models/*.txt``): a first line ``K D 0 0``
(K components, D output dimensions), then per component a line ``prior 0 ... 0`` (1+D
numbers), a line with the (1+D) mean, phase first, and 1+D lines of the (1+D)x(1+D)
covariance. The files round to 5 decimals, so their priors sum to 1 within about 1e-5.

``npz`` is this project's layout for a mixture from any other learner, one guide per file:

* ``priors`` (K,): non-negative, summing to 1;
* ``means`` (K, 4): phase first, then x, y, z;
* ``covariances`` (K, 4, 4): over (phase, x, y, z), symmetric positive definite.

Both: the phase runs from 0 (start) to 1 (end), positions are in ``--units``. Priors within
:data:`PRIOR_TOLERANCE` of summing to 1 are renormalised (a note says so); anything further
off, a covariance that is not positive definite or a malformed file is a :class:`GMMFileError`
naming the file, the line or array, and what is valid.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pvf_gym.guides.demos import UNITS_PER_METRE
from pvf_gym.guides.gmr import GMM, gmr_reference
from pvf_gym.guides.library import GuideLibrary
from pvf_gym.placement import Transform

FloatArray = NDArray[np.float64]

FORMATS = ("graiola", "npz")
"""``--format`` choices of ``pvf guides import``."""
PRIOR_TOLERANCE = 1e-3
"""Priors summing to 1 within this are renormalised; the authors' files are off by ~1e-5."""
POSITION_DIMS = 3
"""Output dimensions a guide needs: x, y, z."""


class GMMFileError(ValueError):
    """A GMM file that cannot be a guide; the message names the file and the line or array."""


@dataclass(frozen=True)
class ImportedGMM:
    """One file's mixture, in the file's units, and the note its reading left (or None)."""

    path: Path
    gmm: GMM
    note: str | None


def _checked_priors(priors: FloatArray, where: str) -> tuple[FloatArray, str | None]:
    """Priors renormalised when within :data:`PRIOR_TOLERANCE` of 1, with a note; else GMMFileError."""
    total = float(priors.sum())
    if np.any(priors < 0.0) or abs(total - 1.0) > PRIOR_TOLERANCE:
        raise GMMFileError(
            f"{where}: priors {priors.tolist()} sum to {total:.6g}; they must be >= 0 and sum "
            f"to 1 within {PRIOR_TOLERANCE:g}"
        )
    if total == 1.0:
        return priors, None
    return priors / total, f"priors summed to {total:.6g}, renormalised to 1"


def _mixture(
    path: Path,
    priors: FloatArray,
    means: FloatArray,
    covs: FloatArray,
    where: str,
    cov_where: list[str],
) -> ImportedGMM:
    """Validate and build the GMM; ``where`` locates the priors, ``cov_where[k]`` covariance k."""
    priors, note = _checked_priors(priors, where)
    for k, cov in enumerate(covs):
        sym = 0.5 * (cov + cov.T)
        if np.abs(cov - cov.T).max() > 1e-9 * max(np.abs(cov).max(), 1e-300):
            raise GMMFileError(f"{cov_where[k]}: covariance of component {k} is not symmetric")
        if np.linalg.eigvalsh(sym).min() <= 0.0:
            raise GMMFileError(
                f"{cov_where[k]}: covariance of component {k} is not positive definite "
                f"(smallest eigenvalue {np.linalg.eigvalsh(sym).min():.3g}); it must be "
                "symmetric positive definite"
            )
        covs[k] = sym
    return ImportedGMM(path, GMM(priors, means, covs), note)


def read_graiola(path: str | Path) -> ImportedGMM:
    """Read one mixture in the authors' text format (see the module docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise GMMFileError(f"{path}: cannot read it as text ({exc})") from None
    rows = [(i + 1, line.split()) for i, line in enumerate(text.splitlines()) if line.strip()]

    def numbers(j: int, count: int, what: str) -> FloatArray:
        if j >= len(rows):
            raise GMMFileError(
                f"{path}: ends after line {rows[-1][0] if rows else 0}; expected {what} "
                f"({count} numbers) next"
            )
        lineno, tokens = rows[j]
        try:
            values = np.array([float(t) for t in tokens])
        except ValueError:
            values = np.array([])
        if values.shape != (count,) or not np.all(np.isfinite(values)):
            raise GMMFileError(
                f"{path}: line {lineno}: expected {what}, {count} finite numbers, got "
                f"{' '.join(tokens)!r}"
            )
        return values

    head = numbers(0, 4, "the header 'K D 0 0'")
    k, d = head[0], head[1]
    if k != int(k) or k < 1 or d != int(d):
        raise GMMFileError(
            f"{path}: line {rows[0][0]}: header 'K D 0 0' needs integers K >= 1 and D"
        )
    k, d = int(k), int(d)
    if d != POSITION_DIMS:
        raise GMMFileError(
            f"{path}: line {rows[0][0]}: D = {d} output dimensions; a guide needs D = "
            f"{POSITION_DIMS} (x y z after the phase)"
        )
    n = 1 + d
    priors, means, covs = np.zeros(k), np.zeros((k, n)), np.zeros((k, n, n))
    cov_where: list[str] = []
    prior_lines: list[str] = []
    j = 1
    for c in range(k):
        prior_lines.append(str(rows[j][0]) if j < len(rows) else "?")
        priors[c] = numbers(j, n, f"component {c}'s line 'prior 0 0 0'")[0]
        means[c] = numbers(j + 1, n, f"component {c}'s mean (phase x y z)")
        first = rows[min(j + 2, len(rows) - 1)][0]
        covs[c] = [
            numbers(j + 2 + r, n, f"row {r} of component {c}'s covariance") for r in range(n)
        ]
        cov_where.append(f"{path}: lines {first}-{rows[j + 1 + n][0]}")
        j += 2 + n
    if j < len(rows):
        raise GMMFileError(
            f"{path}: line {rows[j][0]}: more lines than the header's K = {k} components hold"
        )
    where = f"{path}: line{'s' if k > 1 else ''} {', '.join(prior_lines)} (the priors)"
    return _mixture(path, priors, means, covs, where, cov_where)


NPZ_ARRAYS = ("priors", "means", "covariances")
"""The arrays of one guide in the ``npz`` format (see the module docstring)."""


def read_npz_gmm(path: str | Path) -> ImportedGMM:
    """Read one mixture in the ``npz`` layout (see the module docstring)."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise GMMFileError(f"{path}: not an .npz file (a zip of arrays); text files in the "
                           "authors' format take --format graiola")  # fmt: skip
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [a for a in NPZ_ARRAYS if a not in data.files]
            if missing:
                raise GMMFileError(
                    f"{path}: missing arrays {missing}; a GMM file holds priors (K,), means "
                    f"(K, 4) and covariances (K, 4, 4) (has {data.files})"
                )
            arrays = [np.asarray(data[a], dtype=np.float64) for a in NPZ_ARRAYS]
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        if isinstance(exc, GMMFileError):
            raise
        raise GMMFileError(f"{path}: not a readable .npz file of a GMM ({exc})") from None
    priors, means, covs = arrays
    k = priors.shape[0] if priors.ndim == 1 else 0
    for name, arr, shape in (("priors", priors, (k,)), ("means", means, (k, 4)),
                             ("covariances", covs, (k, 4, 4))):  # fmt: skip
        if k < 1 or arr.shape != shape:
            raise GMMFileError(
                f"{path}: array {name} has shape {arr.shape}; expected {shape if k else '(K,)'} "
                "with K >= 1 components (phase first, then x, y, z)"
            )
        if not np.all(np.isfinite(arr)):
            raise GMMFileError(f"{path}: array {name} holds non-finite values (NaN or inf)")
    return _mixture(path, priors, means, covs.copy(), f"{path}: array priors",
                    [f"{path}: array covariances[{c}]" for c in range(k)])  # fmt: skip


READERS = {"graiola": read_graiola, "npz": read_npz_gmm}
"""One reader per ``--format``."""


def affine_gmm(gmm: GMM, linear: FloatArray, offset: FloatArray) -> GMM:
    """The mixture of ``(s, A x + b)``: means ``A mu_x + b``, covariances ``diag(1, A) Σ diag(1, A)ᵀ``.

    An affine map of the position leaves every GMR result mapped the same way (each
    component's regression line and tube are mapped; the responsibilities depend on the
    phase alone), so a guide scaled, moved or turned is the same guide in a new frame.
    """
    full = np.eye(4)
    full[1:, 1:] = linear
    means = gmm.means.copy()
    means[:, 1:] = means[:, 1:] @ np.asarray(linear).T + np.asarray(offset)
    covs = np.einsum("ij,kjl,ml->kim", full, gmm.covariances, full)
    return GMM(gmm.priors, means, covs)


def common_start(gmms: Sequence[GMM]) -> FloatArray:
    """The guides' start: the mean of their GMR means at phase 0 (m)."""
    return np.mean([gmr_reference(g, np.zeros(1))[0][0] for g in gmms], axis=0)


def import_library(
    paths: Sequence[str | Path],
    fmt: str,
    names: Sequence[str] | None = None,
    units: str = "m",
    transform: Transform | None = None,
) -> tuple[GuideLibrary, list[str]]:
    """One guide per file, in metres and placed by ``transform``; (library, notes).

    Names default to the file names without suffix. The transform turns about the guides'
    :func:`common_start` once in metres. ``notes`` are the renormalisations, one line each.
    """
    if fmt not in READERS:
        raise ValueError(f"unknown GMM format {fmt!r}; valid: {', '.join(FORMATS)}")
    if units not in UNITS_PER_METRE:
        raise ValueError(f"unknown units {units!r}; valid: {', '.join(UNITS_PER_METRE)}")
    paths = [Path(p) for p in paths]
    rule = "file names" if names is None else "--names"
    names = [p.stem for p in paths] if names is None else list(names)
    if len(names) != len(paths):
        raise ValueError(f"--names gives {len(names)} names for {len(paths)} files")
    read = [READERS[fmt](p) for p in paths]
    scale = 1.0 / UNITS_PER_METRE[units]
    gmms = [affine_gmm(r.gmm, scale * np.eye(3), np.zeros(3)) for r in read]
    place = transform or Transform()
    start = common_start(gmms)
    moved = place.apply(np.zeros(3), start)
    gmms = [affine_gmm(g, place.rotation, moved) for g in gmms]
    notes = [f"{r.path}: {r.note}" for r in read if r.note is not None]
    meta = {"source": [str(p) for p in paths], "format": fmt, "file_units": units,
            "transform": {"translation": list(place.translation), "yaw_deg": place.yaw_deg},
            "naming": {"rule": rule}}  # fmt: skip
    return GuideLibrary(gmms, names, meta), notes
