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
* every numpy array and every plain value (bool, int, float, str) the env holds itself
  (measures, goal, contact state, collision count, warning count, the reset flag), and its
  random generator.

Generic over the env's attributes on purpose: state a later change adds to the env as an
array or a plain value is carried without a change here.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from pvf_gym.envs.cupboard import CupboardEnv

_PLAIN = (bool, int, float, str)


def copy_state(src: CupboardEnv, dst: CupboardEnv, memo: dict[int, Any] | None = None) -> None:
    """Make ``dst`` (built with ``src``'s kwargs) continue exactly as ``src`` would."""
    mujoco.mj_copyData(dst.scene.data, dst.scene.model, src.scene.data)
    a, b = src.controller, dst.controller
    for mine, theirs in ((a.state, b.state), (a.outputs, b.outputs)):
        for x, y in zip(mine, theirs, strict=True):
            np.copyto(y, x)
    np.copyto(b.workspace, a.workspace)
    if a.method.python is not None:
        b.method = dataclasses.replace(b.method, python=copy.deepcopy(a.method.python, memo))
    own = dst.__dict__
    for key, value in src.__dict__.items():
        if isinstance(value, np.ndarray) and key in own and own[key].shape == value.shape:
            np.copyto(own[key], value)
        elif isinstance(value, _PLAIN):
            own[key] = value
        elif isinstance(value, np.random.Generator):
            own[key] = copy.deepcopy(value, memo)
