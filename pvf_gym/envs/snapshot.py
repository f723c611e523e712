"""Carry one env's whole simulation state into another env built with the same kwargs.

``copy.deepcopy`` of a :class:`~pvf_gym.envs.CupboardEnv` builds a fresh env from the same
kwargs (as pickling does) and then calls :func:`copy_state`, so that the copy continues
exactly as the original would: for planning and search from a state reached in an episode.

The env cannot be deep-copied attribute by attribute: its compiled loop holds addresses of
``mjData`` and named tuples of views into it, which a copy would leave pointing at the
original. A fresh env has its own such bindings, so only values are copied, in place:

* ``mjData`` whole, by ``mj_copyData`` (positions, velocities, warnings, time, the contact
  and sensor arrays, mocap bodies): into the existing buffers, so every view stays valid;
* the controller's state, outputs and workspace (phases, weights, tank, held orientation and
  posture, mode, the assistance method's state, the last tick's results); a Python
  assistance method (``MODULE:FACTORY``) keeps its state in itself, so it is deep-copied;
* the step core's episode state (:meth:`~pvf_gym.envs.core.StepCore.copy_from`: counters,
  the last observation and step results, the task);
* the env's own episode state, by name (:data:`ENV_ARRAYS`, :data:`ENV_VALUES`): the last
  tick's Jacobians, inertia and guide evaluation (the next physics step applies the force
  through that Jacobian before it recomputes it), the held force, the measures, the goal,
  the contact state, the task and the reset flag, and its random generator.

Named rather than every attribute found, so that what a copy carries can be read here, and
an attribute that only looks like state (a constant array, a view of another owner's
buffer) is not copied by accident. An episode-state attribute added to the env belongs in
these lists; ``tests/test_env_conventions.py`` checks that a copy continues exactly as the
original.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from pvf_gym.envs.cupboard import CupboardEnv

ENV_ARRAYS = (
    "_jac", "_minv_jt", "_m_qd", "_means", "_jac_vm", "_cov", "_force", "_obs32",
    "_measures", "_goal", "_place", "_contact_state",
)  # fmt: skip
"""The env's arrays an episode changes, copied in place (the compiled loop holds views)."""
ENV_VALUES = ("_current_task", "_needs_reset", "_np_random_seed")
"""The env's plain values an episode changes."""


def copy_state(src: CupboardEnv, dst: CupboardEnv, memo: dict[int, Any] | None = None) -> None:
    """Make ``dst`` (built with ``src``'s kwargs) continue exactly as ``src`` would."""
    mujoco.mj_copyData(dst.scene.data, dst.scene.model, src.scene.data)
    a, b = src.controller, dst.controller
    for mine, theirs in ((a.state, b.state), (a.outputs, b.outputs)):
        for x, y in zip(mine, theirs, strict=True):
            np.copyto(y, x)
    np.copyto(b.workspace, a.workspace)
    dst.core.copy_from(src.core)
    if a.method.python is not None:
        b.method = dataclasses.replace(b.method, python=copy.deepcopy(a.method.python, memo))
    for name in ENV_ARRAYS:
        np.copyto(getattr(dst, name), getattr(src, name))
    for name in ENV_VALUES:
        setattr(dst, name, getattr(src, name))
    dst._np_random = copy.deepcopy(src._np_random, memo)
