"""The interface every set of guides offers to the controller and the env.

A guide is the rail of one virtual mechanism: for a phase s in [0, 1] it gives the
cart position x(s) (eq. 1), the rail tangent J(s) = dx/ds used in eq. (2) and (7), and
the covariance Sigma(s) used by the activation weight of eq. (22). A *guide set*
evaluates all of its N guides in one call, each at its own phase, because the env needs
all carts at every physics step and a per-guide Python loop would dominate the tick.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@runtime_checkable
class GuideSet(Protocol):
    """N guides over the phase interval [0, 1], evaluated together.

    Implementations: :class:`pvf_gym.guides.spline.SplineGuides` (hand-placed
    via-points, constant covariance tube) and :class:`pvf_gym.guides.library.GuideLibrary`
    (GMR on a GMM learned from demonstrations).
    """

    @property
    def names(self) -> list[str]:
        """Guide names, one per guide, in evaluation order (the task names for the cupboard)."""
        ...

    def __len__(self) -> int:
        """Number of guides N."""
        ...

    def evaluate(self, phases: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Evaluate guide i at ``phases[i]``.

        Args:
            phases: shape (N,), values in [0, 1].

        Returns:
            ``(means (N, 3), jacobians (N, 3), covariances (N, 3, 3))`` in metres,
            metres per unit phase and square metres.
        """
        ...

    def evaluate_into(
        self,
        phases: FloatArray,
        means: FloatArray,
        jacobians: FloatArray,
        covariances: FloatArray,
    ) -> None:
        """Same as :meth:`evaluate`, writing into preallocated float64 C-contiguous arrays.

        This is the per-physics-step path: it must not allocate or loop over guides in
        Python.
        """
        ...


_F64 = np.dtype(np.float64)


class PackedGuideSet:
    """What the built-in guide sets share: names, ``evaluate`` and the hot path's checks.

    Subclasses call ``_set_names`` and implement ``_kernel``, the compiled
    evaluation on already checked arrays. ``evaluate_into`` checks shapes and dtypes on
    every call (a few hundred ns) because a wrong-sized output array would otherwise let
    compiled code write past its end.
    """

    _names: list[str]

    def _set_names(self, names: list[str]) -> None:
        self._names = list(names)
        n = len(names)
        self._shape, self._shape_vec, self._shape_mat = (n,), (n, 3), (n, 3, 3)

    @property
    def names(self) -> list[str]:
        """Guide names in evaluation order."""
        return list(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def _kernel(
        self, phases: FloatArray, means: FloatArray, jacobians: FloatArray, covariances: FloatArray
    ) -> int:
        """Evaluate into the outputs; return -1, or the index of a guide with a bad phase."""
        raise NotImplementedError

    def evaluate(self, phases: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Evaluate guide i at ``phases[i]`` (shape (N,)); see :meth:`GuideSet.evaluate`."""
        phases = np.ascontiguousarray(phases, dtype=np.float64)
        n = len(self._names)
        means, jac, cov = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        self.evaluate_into(phases, means, jac, cov)
        return means, jac, cov

    def evaluate_into(
        self, phases: FloatArray, means: FloatArray, jacobians: FloatArray, covariances: FloatArray
    ) -> None:
        """Hot path: compiled evaluation into preallocated float64 arrays, no allocation."""
        if (
            phases.shape != self._shape
            or means.shape != self._shape_vec
            or jacobians.shape != self._shape_vec
            or covariances.shape != self._shape_mat
            or phases.dtype != _F64
            or means.dtype != _F64
            or jacobians.dtype != _F64
            or covariances.dtype != _F64
        ):
            self._raise_bad_arrays(phases, means, jacobians, covariances)
        bad = self._kernel(phases, means, jacobians, covariances)
        if bad >= 0:
            raise ValueError(f"phase of guide {self._names[bad]!r} is not finite: {phases[bad]}")

    def _raise_bad_arrays(self, *arrays: FloatArray) -> None:
        """Name the argument whose shape or dtype is wrong (kept off the hot path)."""
        n = len(self._names)
        expected = [(n,), (n, 3), (n, 3), (n, 3, 3)]
        labels = ["phases", "means", "jacobians", "covariances"]
        for label, arr, shape in zip(labels, arrays, expected, strict=True):
            if arr.shape != shape:
                raise ValueError(f"{label} must have shape {shape}, got {arr.shape}")
            if arr.dtype != _F64:
                raise ValueError(f"{label} must be float64, got {arr.dtype}")
