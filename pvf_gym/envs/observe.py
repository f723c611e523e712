"""What the env reports after each operator step, computed in one compiled call.

Building the observation, the tracking error against the reference path and the
success test from a dozen small numpy operations cost more than the ten physics steps
they follow; this kernel does them in one pass over preallocated arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from pvf_gym.conventions import (
    OBS_FORCE,
    OBS_GOAL,
    OBS_SIZE,
    OBS_TO_GOAL,
    OBS_VELOCITY,
    OBS_WRIST,
)
from pvf_gym.envs.reference import PathArrays, closest_on_path

# Layout of the ``out`` vector of observe().
O_TRACKING, O_TO_GO, O_SUCCESS, O_GOAL_DIST = range(4)

# The observation layout of pvf_gym.conventions as plain ints (numba folds them as constants).
_X, _V, _G = OBS_WRIST.start, OBS_VELOCITY.start, OBS_GOAL.start
_TG, _F = OBS_TO_GOAL.start, OBS_FORCE.start


class ObserveInputs(NamedTuple):
    """Everything :func:`observe` reads and writes for one copy and task, bound once.

    Views into ``mjData`` and the controller's outputs: ``x`` the wrist position, ``v`` its
    velocity, ``f_res`` the assistance force, ``obj`` the object's position; the task's
    ``goal`` and ``place`` (3,); ``inv_max_force`` 1 / ``max_force``; ``bounds`` (15,) the
    observation's bounds; the success test's ``success_tolerance`` (m) and
    ``success_speed`` (m/s); the task's reference ``path``; the outputs ``obs`` (15,) float32
    and ``out`` (4,) (see ``O_*``).
    """

    x: np.ndarray
    v: np.ndarray
    goal: np.ndarray
    f_res: np.ndarray
    obj: np.ndarray
    place: np.ndarray
    inv_max_force: float
    bounds: np.ndarray
    success_tolerance: float
    success_speed: float
    path: PathArrays
    obs: np.ndarray
    out: np.ndarray


@njit(cache=True)
def observe(a: ObserveInputs) -> None:
    """Fill ``a.obs`` (15,) float32 and ``a.out`` [tracking error, path to go, success, goal
    distance].

    The observation layout is the one documented in the env; every entry is clipped to
    ``bounds``. Success: object within ``success_tolerance`` of ``place`` and wrist
    slower than ``success_speed``. Tracking error and path to go are those of
    :meth:`~pvf_gym.envs.reference.ReferencePath.closest`.
    """
    x, v, goal, f_res, obj, place = a.x, a.v, a.goal, a.f_res, a.obj, a.place
    inv_max_force, bounds, obs, out, path = a.inv_max_force, a.bounds, a.obs, a.out, a.path
    success_tolerance, success_speed = a.success_tolerance, a.success_speed
    for r in range(3):
        obs[_X + r] = x[r]
        obs[_V + r] = v[r]
        obs[_G + r] = goal[r]
        obs[_TG + r] = goal[r] - x[r]
        obs[_F + r] = f_res[r] * inv_max_force
    for r in range(OBS_SIZE):
        obs[r] = min(max(obs[r], -bounds[r]), bounds[r])

    dist, to_go = closest_on_path(
        x, path.start, path.seg, path.seg_len_sq, path.seg_len, path.to_go_after
    )
    out[O_TRACKING] = dist
    out[O_TO_GO] = to_go

    gap = 0.0
    speed = 0.0
    goal_dist = 0.0
    for r in range(3):
        gap += (obj[r] - place[r]) ** 2
        speed += v[r] ** 2
        goal_dist += (goal[r] - x[r]) ** 2
    out[O_SUCCESS] = 1.0 if (gap < success_tolerance**2 and speed < success_speed**2) else 0.0
    out[O_GOAL_DIST] = np.sqrt(goal_dist)
