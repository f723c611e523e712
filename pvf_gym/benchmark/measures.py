"""Per-episode measures of the three-mode comparison (the paper's Fig. 4, plus two).

Every measure is computed from an :class:`~pvf_gym.benchmark.episode.EpisodeLog`, i.e.
from the env's documented ``info`` terms at the operator rate:

* ``time_s``: execution time, from reset to the step that succeeded (or to truncation);
* ``tracking_error_cm`` / ``max_error_cm``: mean and max of ``info["tracking_error"]``
  over the steps after reset, in cm: the distance to the intended task's reference path,
  the same path in every mode;
* ``collided`` / ``n_collisions``: any contact with the cupboard, and the number of
  contact events (transitions into contact);
* ``effort_Ns``: the operator's effort ∫‖F_h‖ dt, with the force of each step held for
  the step's duration (as the env applies it);
* ``success``;
* ``recognition_s`` (multi only): the time from the first motion to the recognition of
  the intended guide; None if the operator never moves or the guide is never recognised;
* ``method``: the env's assistance method in "multi" (``paper`` by default), empty in the
  other modes, where no method applies;
* ``trapped_s``: the time the person pushes and nothing moves: wrist speed below
  :data:`TRAPPED_SPEED` while the operator's force exceeds :data:`TRAPPED_FORCE` and the
  object is not at its placement point;
* ``wrong_guide_s``: the time a guide other than the intended one holds the largest
  applied weight (``info["guide_weights"]``), above :data:`WRONG_GUIDE_WEIGHT`;
* ``disagreement_Ns``: ∫ max(0, −F_op · F_as/‖F_as‖) dt, the force the person spends
  against the assistance;
* ``recognised`` (multi only): the intended guide holds the largest applied weight at
  the end; ``final_guide``: the guide that holds it then (empty if no weight is positive).

The intended guide is the operator's intent at each moment (``operator.intent`` where an
operator has one, e.g. a person who changes their mind, else the episode's task; see
:func:`~pvf_gym.benchmark.episode.run_episode`), for ``recognition_s`` too.

Recognition time, precisely. Row t of the log is the state after step t (row 0 the
reset), and row t's force is the one held during step t. The *motion onset* is the first
step t >= 1 in which the operator moves the wrist: its speed over the step,
‖x_t − x_{t−1}‖ / dt, exceeds :data:`ONSET_SPEED` (2 cm/s), or its force ‖F_h,t‖ is not
zero. That motion begins at (t_onset − 1)·dt, the start of the step. The guide counts as
recognised at the first row t_r >= t_onset from which it holds the largest applied weight
(``info["guide_weights"]``: the weights the method applies, whatever its own intent
estimate) to the end, and ``recognition_s = (t_r − t_onset + 1)·dt``: the time from the
start of the first motion to the first weights that have seen it and hold (row t's weights
are compared with the guide intended during step t). One definition of "recognised" for
every method, the same as ``recognised``: an episode has a recognition time exactly when
the intended guide holds the weight at the end (and the operator moved). It is measured
from the motion rather than from reset so that an operator who waits before moving is
not charged for waiting, and it is at least one step (20 ms) because no weight can have
reacted to a motion before the step that made it: when the intended guide already holds
the weight at reset, the value says "recognised as soon as the motion started", not 0 s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym.benchmark.episode import EpisodeLog

ONSET_SPEED = 0.02
"""Wrist speed in m/s above which the operator counts as moving (motion onset)."""

TRAPPED_SPEED = 0.02
"""Wrist speed in m/s below which a pushing person counts as trapped."""
TRAPPED_FORCE = 10.0
"""Operator force in N above which the person counts as pushing (for ``trapped_s``)."""
WRONG_GUIDE_WEIGHT = 0.5
"""Applied weight above which a guide that is not the intended one counts as holding."""

COLUMNS = (
    "user", "task", "mode", "episode", "seed", "time_s", "tracking_error_cm", "max_error_cm",
    "collided", "n_collisions", "effort_Ns", "success", "recognition_s",
    "method", "trapped_s", "wrong_guide_s", "disagreement_Ns", "recognised", "final_guide",
)  # fmt: skip
"""The columns of ``episodes.csv``, in order (fixed: outside checks read them). The
columns after ``recognition_s`` were appended later; those before are unchanged."""
APPENDED = COLUMNS[COLUMNS.index("recognition_s") + 1 :]
"""The columns added with the assistance methods (issue 19), after the original ones."""

MEASURES = (
    "time_s", "tracking_error_cm", "max_error_cm", "collided", "n_collisions", "effort_Ns",
    "success", "recognition_s", "trapped_s", "wrong_guide_s", "disagreement_Ns", "recognised",
)  # fmt: skip
"""The numeric measures, in table order."""


def tracking_errors_cm(log: EpisodeLog) -> tuple[float, float]:
    """Mean and max tracking error over the steps after reset, in cm."""
    errors = log.tracking_errors[1:] if log.n_steps > 0 else log.tracking_errors
    return 100.0 * float(np.mean(errors)), 100.0 * float(np.max(errors))


def effort(operator_forces: NDArray[np.float64], dt: float) -> float:
    """∫‖F_h‖ dt in N·s; row t (t >= 1) is the force held during step t, row 0 the reset."""
    return float(np.linalg.norm(operator_forces[1:], axis=1).sum() * dt)


def motion_onset(
    positions: NDArray[np.float64], operator_forces: NDArray[np.float64], dt: float
) -> int | None:
    """The first step t >= 1 with wrist speed > :data:`ONSET_SPEED` or a non-zero force.

    None when the operator never moves. Rows as in :class:`EpisodeLog`: row t is after
    step t, and force row t is the force held during step t.
    """
    if len(positions) < 2:
        return None
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / dt
    force = np.linalg.norm(operator_forces[1:], axis=1)
    moving = np.nonzero((speed > ONSET_SPEED) | (force > 0.0))[0]
    return None if moving.size == 0 else int(moving[0]) + 1


def holding(weights: NDArray[np.float64], intended: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Row t: whether the intended guide alone holds the largest applied weight (:func:`holder`).

    ``weights`` (T+1, N) are the applied weights after each step (``info["guide_weights"]``,
    every method's own, after the energy tank), ``intended[t]`` the intended guide then.
    """
    return np.array([holder(w) == int(i) for w, i in zip(weights, intended, strict=True)])


def recognition_time(
    holds: NDArray[np.bool_], dt: float, onset: int | None = 1
) -> float | None:
    """Time from the start of the motion to recognition (module docstring); None if none.

    Row t of ``holds`` says whether the intended guide holds the largest applied weight
    after step t (:func:`holding`); ``onset`` is the motion onset step
    (:func:`motion_onset`), None if there was none. Recognised means holding it at the
    end, the one definition the report uses for every method.
    """
    if onset is None or onset >= len(holds):
        return None
    if not holds[-1]:
        return None
    lost = np.nonzero(~holds)[0]
    first_hold = 0 if lost.size == 0 else int(lost[-1]) + 1
    return (max(first_hold, onset) - onset + 1) * dt


def step_speeds(positions: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Wrist speed over each step, ‖x_t − x_{t−1}‖ / dt; entry t−1 is step t."""
    return np.linalg.norm(np.diff(positions, axis=0), axis=1) / dt


def trapped_time(
    positions: NDArray[np.float64],
    operator_forces: NDArray[np.float64],
    object_distances: NDArray[np.float64],
    tolerance: float,
    dt: float,
) -> float:
    """Seconds of steps where the person pushes (> TRAPPED_FORCE) and nothing moves.

    Step t counts when its wrist speed is below :data:`TRAPPED_SPEED`, the force held
    during it exceeds :data:`TRAPPED_FORCE`, and after it the object is ``tolerance`` or
    more from its placement point (``object_distances[t]``), i.e. not at its place.
    """
    if len(positions) < 2:
        return 0.0
    slow = step_speeds(positions, dt) < TRAPPED_SPEED
    pushing = np.linalg.norm(operator_forces[1:], axis=1) > TRAPPED_FORCE
    away = object_distances[1:] >= tolerance
    return float(np.count_nonzero(slow & pushing & away)) * dt


def holder(weights: NDArray[np.float64]) -> int | None:
    """The guide that alone holds the largest positive applied weight, else None (a tie, all 0)."""
    top = float(np.max(weights)) if weights.size else 0.0
    if top <= 0.0 or np.count_nonzero(weights == top) > 1:
        return None
    return int(np.argmax(weights))


def wrong_guide_time(weights: NDArray[np.float64], intended: NDArray[np.int64], dt: float) -> float:
    """Seconds of steps after which a guide other than the intended one holds the weight.

    Row t of ``weights`` (T+1, N) holds the applied weights after step t, ``intended[t]``
    the intended guide's index then. Step t counts when the largest weight of the other
    guides exceeds both :data:`WRONG_GUIDE_WEIGHT` and the intended guide's weight.
    """
    if len(weights) < 2:
        return 0.0
    w = weights[1:]
    rows = np.arange(len(w))
    own = w[rows, intended[1:]]
    others = w.copy()
    others[rows, intended[1:]] = -np.inf
    best_other = others.max(axis=1) if w.shape[1] > 1 else np.full(len(w), -np.inf)
    wrong = (best_other > WRONG_GUIDE_WEIGHT) & (best_other > own)
    return float(np.count_nonzero(wrong)) * dt


def disagreement(
    operator_forces: NDArray[np.float64], assistance_forces: NDArray[np.float64], dt: float
) -> float:
    """∫ max(0, −F_op · F_as/‖F_as‖) dt in N·s: the person's force against the assistance.

    Row t (t >= 1) pairs the force held during step t with the assistance reported after
    it; a step without assistance (‖F_as‖ = 0) adds nothing.
    """
    f_op, f_as = operator_forces[1:], assistance_forces[1:]
    norm = np.linalg.norm(f_as, axis=1)
    along = np.einsum("ij,ij->i", f_op, f_as)
    against = np.where(norm > 0.0, -along / np.where(norm > 0.0, norm, 1.0), 0.0)
    return float(np.maximum(against, 0.0).sum() * dt)


def episode_measures(log: EpisodeLog, mode: str) -> dict[str, Any]:
    """The measures of one episode, keyed as in :data:`COLUMNS` (all but the design's keys)."""
    mean_err, max_err = tracking_errors_cm(log)
    intended = log.intended_indices()
    final = holder(log.weights[-1])
    recognition = recognised = None
    if mode == "multi":
        holds = holding(log.weights, intended)
        recognition = recognition_time(
            holds, log.dt, motion_onset(log.positions, log.operator_forces, log.dt)
        )
        recognised = bool(holds[-1])  # the same definition as the recognition time's
    return {
        "time_s": log.duration,
        "tracking_error_cm": mean_err,
        "max_error_cm": max_err,
        "collided": log.n_collisions > 0,
        "n_collisions": log.n_collisions,
        "effort_Ns": effort(log.operator_forces, log.dt),
        "success": log.success,
        "recognition_s": recognition,
        "method": log.method if mode == "multi" else "",
        "trapped_s": trapped_time(
            log.positions, log.operator_forces, log.object_distances, log.place_tolerance, log.dt
        ),
        "wrong_guide_s": wrong_guide_time(log.weights, intended, log.dt),
        "disagreement_Ns": disagreement(log.operator_forces, log.assistance_forces, log.dt),
        "recognised": recognised,
        "final_guide": "" if final is None else log.guide_names[final],
    }
