"""One compiled entry point for the built-in guide kinds, callable from numba code.

The env's compiled physics loop must evaluate the guides at every physics step without
returning to Python. numba needs one fixed signature to cache that loop, so both
built-in kinds hand over their packed arrays in the same :class:`CompiledGuides` tuple
(with empty arrays for the other kind) and :func:`evaluate_compiled` dispatches on
``kind``. A user-defined :class:`~pvf_gym.guides.base.GuideSet` has no such tuple; the env
then runs its plain Python loop around ``evaluate_into`` instead.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pvf_gym.guides.base import GuideSet
from pvf_gym.guides.gmr import gmr_kernel
from pvf_gym.guides.library import GuideLibrary
from pvf_gym.guides.spline import SplineGuides, _spline_kernel

KIND_SPLINE = 0
KIND_GMR = 1


class CompiledGuides(NamedTuple):
    """Packed arrays of one guide set; see ``SplineGuides``/``GuideLibrary`` for layouts."""

    kind: int
    spline_intervals: NDArray[np.int64]
    spline_breaks: NDArray[np.float64]
    spline_coeffs: NDArray[np.float64]
    spline_var: NDArray[np.float64]
    gmr_counts: NDArray[np.int64]
    gmr_params: NDArray[np.float64]


def empty_spline() -> tuple[
    NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]
]:
    """Placeholders of the right dtype and rank for the spline fields."""
    return np.zeros(0, np.int64), np.zeros((0, 0)), np.zeros((0, 0, 4, 3)), np.zeros(0)


def empty_gmr() -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Placeholders of the right dtype and rank for the GMR fields."""
    return np.zeros(0, np.int64), np.zeros((0, 0, 0))


def compile_guides(guides: GuideSet) -> CompiledGuides | None:
    """The packed arrays of a built-in guide set, or None for any other ``GuideSet``."""
    if isinstance(guides, SplineGuides):
        return CompiledGuides(
            KIND_SPLINE, guides._n_int, guides._breaks, guides._coeffs, guides._var, *empty_gmr()
        )
    if isinstance(guides, GuideLibrary):
        return CompiledGuides(KIND_GMR, *empty_spline(), guides._counts, guides._params)
    return None


@njit(cache=True, nogil=True)
def evaluate_compiled(
    packed: CompiledGuides,
    phases: NDArray[np.float64],
    means: NDArray[np.float64],
    jacobians: NDArray[np.float64],
    covariances: NDArray[np.float64],
) -> int:
    """Evaluate guide i at ``phases[i]`` into the outputs; -1, or the first bad guide index."""
    if packed.kind == KIND_SPLINE:
        return _spline_kernel(
            phases, packed.spline_intervals, packed.spline_breaks, packed.spline_coeffs,
            packed.spline_var, means, jacobians, covariances,
        )  # fmt: skip
    return gmr_kernel(phases, packed.gmr_counts, packed.gmr_params, means, jacobians, covariances)
