"""The simplest operator: push straight at the goal and brake near it.

It is the "careless straight push" of the scene design: without guides it runs into the
cupboard's side wall; with guides the rails turn the same push into a clean placement.
It reads only what a person has: the observation (where the wrist and the goal are).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym.benchmark.operator import BoundOperator, EnvFacts
from pvf_gym.conventions import DEFAULT_MAX_FORCE, OBS_GOAL, OBS_VELOCITY, OBS_WRIST


class StraightPushOperator(BoundOperator):
    """Force = saturate(stiffness·(goal − x) − damping·ẋ), as a fraction of ``max_force``.

    Args:
        stiffness: N/m of the operator's pull toward the goal.
        damping: N·s/m of the operator's braking.
        max_force: the env's ``max_force`` in N, to turn newtons into actions (replaced by
            the env's own when the benchmark calls :meth:`bind`).
        force_limit: largest force the operator applies, N.
    """

    def __init__(
        self,
        stiffness: float = 150.0,
        damping: float = 40.0,
        max_force: float = DEFAULT_MAX_FORCE,
        force_limit: float = 25.0,
    ) -> None:
        self.stiffness = stiffness
        self.damping = damping
        self.max_force = max_force
        self.force_limit = force_limit

    def on_bind(self, facts: EnvFacts) -> None:
        """Turn newtons into actions with the env's ``max_force``."""
        self.max_force = facts.max_force

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the push is deterministic."""

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        x = obs[OBS_WRIST].astype(np.float64)
        xd = obs[OBS_VELOCITY].astype(np.float64)
        goal = obs[OBS_GOAL].astype(np.float64)
        force = self.stiffness * (goal - x) - self.damping * xd
        norm = float(np.linalg.norm(force))
        if norm > self.force_limit:
            force *= self.force_limit / norm
        return np.clip(force / self.max_force, -1.0, 1.0).astype(np.float32)
