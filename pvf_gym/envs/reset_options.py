"""Checks of the env's reset options ``wrist_position`` and ``qvel``, with errors that say why.

``wrist_position`` is reached by inverse kinematics with the start orientation held (the
tool stays as it is at home). Many points well inside the arm's reach cannot be reached with
that orientation, e.g. near the base, where the forearm would have to fold back past its
joint limits; so a failure is reported as what it is, with the points known to be reachable
with this orientation: those the guides pass, their distance range from the arm's first
joint, and examples (the start and the task goals).

``qvel`` is checked against the arm's joint speed limits (:mod:`pvf_gym.scene.limits`):
a start far beyond them is a state no real arm can be in, and integrating it only produces
a physics error some steps later.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReachHint:
    """What the env knows to be reachable with the start orientation held.

    Attributes:
        anchor: the arm's first joint, m (distances are measured from it).
        bound: the arm's reach bound, m: no pose puts the wrist farther from the anchor.
        nearest, farthest: the distance range of the guides' points from the anchor, m.
        examples: (label, point) pairs known to be reachable: the start and the goals.
    """

    anchor: FloatArray
    bound: float
    nearest: float
    farthest: float
    examples: tuple[tuple[str, FloatArray], ...]


def reach_hint(
    anchor: FloatArray,
    bound: float,
    rails: Sequence[FloatArray],
    examples: Sequence[tuple[str, FloatArray]],
) -> ReachHint:
    """The hint for guides sampled as ``rails`` and the labelled reachable ``examples``."""
    dist = np.concatenate([np.linalg.norm(r - anchor, axis=1) for r in rails])
    return ReachHint(
        np.asarray(anchor, dtype=np.float64).copy(),
        float(bound),
        float(dist.min()),
        float(dist.max()),
        tuple((label, np.asarray(p, dtype=np.float64).copy()) for label, p in examples),
    )


def _point(p: FloatArray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in p) + "]"


def unreachable_message(target: FloatArray, reached: FloatArray, hint: ReachHint) -> str:
    """One line: the IK failed for ``target`` (it ended at ``reached``), and what is reachable."""
    dist = float(np.linalg.norm(target - hint.anchor))
    miss = float(np.linalg.norm(target - reached))
    where = (
        f"beyond the arm's reach of {hint.bound:.2f} m"
        if dist > hint.bound
        else f"within the arm's reach of {hint.bound:.2f} m, but not every such point can be "
        "reached with the tool held as at the start"
    )
    examples = ", ".join(f"{label} {_point(p)}" for label, p in hint.examples)
    return (
        f"reset option wrist_position={_point(target)}: inverse kinematics found no joint angles "
        f"within the joint limits that put the wrist there with the start orientation held (it "
        f"ended {100 * miss:.1f} cm away); the point is {dist:.2f} m from the arm's first joint, "
        f"{where}. Reachable with this orientation: the points the guides pass, "
        f"{hint.nearest:.2f}-{hint.farthest:.2f} m from the first joint, e.g. {examples}"
    )


def check_qvel(
    qvel: FloatArray,
    limits: FloatArray | None,
    joint_names: Sequence[str],
    units: Sequence[str],
) -> FloatArray:
    """Return ``qvel`` if every joint is within its speed limit, else raise naming the first.

    ``limits`` None (the scene gives none) accepts any finite ``qvel``.
    """
    if limits is None:
        return qvel
    over = np.flatnonzero(np.abs(qvel) > limits)
    if over.size:
        j = int(over[0])
        unit = units[j]
        listed = ", ".join(f"{v:.3g}" for v in limits)
        raise ValueError(
            f"reset option qvel: {qvel[j]:.4g} {unit} at joint {joint_names[j]!r} exceeds its "
            f"speed limit of {limits[j]:.3g} {unit}; every |qvel| must be within the arm's joint "
            f"speed limits [{listed}] (the scene file's numeric 'joint_speed_limits')"
        )
    return qvel
