"""The step core: what one operator step means, for one env or for a batch of copies.

:class:`~pvf_gym.envs.cupboard.CupboardEnv` and the native vector env
:class:`~pvf_gym.envs.vector.CupboardVectorEnv` both step through a :class:`StepCore`: the
single env owns one over itself (``n = 1``), the vector env one over its copies. So the
reward terms, the success test, termination, collision counting, physics-error detection and
recovery, and the layout of ``info`` are written once, here, and the two envs agree bit for
bit by construction (``tests/test_vector.py`` still checks it).

One step of the copies is one compiled call, :func:`step_batch`: for each active copy it
clips and scales the action, runs the ``frame_skip`` physics steps with the controller
(:func:`~pvf_gym.envs.physics.simulate_compiled`), computes the observation
(:func:`~pvf_gym.envs.observe.observe`), copies out what ``info`` reports, detects a physics
error (MuJoCo's warning counters rose) and computes the rewards (:func:`finish_row`). Only
the rare paths run in Python: restarting a copy after a physics error, and copies whose
guides have no compiled form (a user's ``GuideSet``), whose physics loop is the Python one.

The copies are anything that meets :class:`Simulated`: the core never reaches into an env's
private state, and an env never into the core's buffers except through this module.

Threads: :func:`step_batch` is compiled ``nogil`` and takes a slice of the copies, so a core
stepping on k threads runs k - 1 slices on a thread pool while the calling thread runs the
first. That is correct because MuJoCo's functions are thread-safe on distinct ``mjData``
(each copy even has its own ``mjModel``) and everything the kernel writes belongs to one
copy or is one row of a batch buffer. How many threads pay is measured on the run itself
(:mod:`pvf_gym.envs.threads`) unless the caller fixes it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple, Protocol

import numpy as np
from numba import njit
from numba.typed import List
from numpy.typing import NDArray

from pvf_gym.control.interface import E_LYAPUNOV, E_STORAGE, E_TANK, G_P, G_PHASE, G_W, V_SATURATED
from pvf_gym.conventions import OBS_SIZE
from pvf_gym.envs.observe import (
    O_GOAL_DIST,
    O_SUCCESS,
    O_TO_GO,
    O_TRACKING,
    ObserveInputs,
    observe,
)
from pvf_gym.envs.physics import PhysicsLoop, simulate_compiled
from pvf_gym.envs.threads import ThreadChooser
from pvf_gym.jit import bound_entry_point
from pvf_gym.scene.mujoco_log import WarningCatcher

# Columns of StepBuffers.scalars, per copy.
S_TRACKING, S_TO_GO, S_SUCCESS, S_GOAL_DIST, S_LYAPUNOV, S_ENERGY, S_TANK, S_SATURATED = range(8)
N_SCALARS = 8

# Columns of StepBuffers.rewards, per copy: the four documented terms and their sum.
R_PROGRESS, R_SUCCESS, R_COLLISION, R_EFFORT, R_TOTAL = range(5)
N_REWARDS = 5
REWARD_KEYS = ("reward_progress", "reward_success", "reward_collision", "reward_effort")

# StepBuffers.weights: the reward weights and the force scale, shared by every copy.
W_PROGRESS, W_SUCCESS, W_COLLISION, W_CONTACT, W_EFFORT, W_MAX_FORCE = range(6)
N_WEIGHTS = 6


class RewardWeights(NamedTuple):
    """The env's reward kwargs and ``max_force`` (see the env's Rewards section)."""

    progress_weight: float
    success_bonus: float
    collision_penalty: float
    contact_penalty: float
    effort_weight: float
    max_force: float


class BatchItem(NamedTuple):
    """One copy's compiled-loop and observation arguments for one task, bound once.

    ``loop`` is what :func:`simulate_compiled` takes after ``n_steps`` (None for a copy
    whose guides have no compiled form); ``observe_args`` what :func:`observe` takes for
    episodes of the task (the reference path is the task's). ``outputs`` is the copy's
    controller output tuple (forces, weights, energies).
    """

    loop: PhysicsLoop | None
    observe_args: ObserveInputs
    outputs: Any


class Simulated(Protocol):
    """What the core needs of each copy (``CupboardEnv`` provides it)."""

    @property
    def compiled(self) -> bool:
        """Whether the copy's physics loop runs compiled (its guides have a compiled form)."""
        ...

    def kernel_arguments(self, task: str) -> BatchItem:
        """The copy's bound kernel arguments for episodes of ``task``."""
        ...

    def episode_start(self) -> tuple[str, NDArray[np.float64], bool, int]:
        """The episode its last reset began: task, goal, contact at the start, warning count."""
        ...

    def simulate_in_python(self, force: NDArray[np.float64]) -> tuple[int, bool, int]:
        """The copy's physics loop in Python: (new collision events, any contact, warnings)."""
        ...

    def restart_from_home(self) -> int:
        """Restart the copy from home after a physics error; its warning count after it."""
        ...

    def warning_text(self) -> str:
        """The copy's MuJoCo warnings in MuJoCo's words, from its counters."""
        ...


class StepBuffers(NamedTuple):
    """Every per-copy value a step reads or writes, one row per copy (see the ``*_`` columns).

    Inputs: ``actions`` (n, 3) the raw actions, ``active`` (n,) uint8 which copies to step,
    ``weights`` (6,). Episode state carried across steps: ``prev_warnings``, ``to_go`` (path
    still to go at the last step, m), ``n_collisions``, ``last_obs`` (the last good
    observation). Outputs of the step: everything else.
    """

    actions: NDArray[np.float64]
    active: NDArray[np.uint8]
    weights: NDArray[np.float64]
    force: NDArray[np.float64]
    effort: NDArray[np.float64]
    events: NDArray[np.int64]
    collided: NDArray[np.bool_]
    warnings: NDArray[np.int64]
    prev_warnings: NDArray[np.int64]
    error: NDArray[np.bool_]
    success: NDArray[np.bool_]
    to_go: NDArray[np.float64]
    n_collisions: NDArray[np.int64]
    obs: NDArray[np.float32]
    last_obs: NDArray[np.float32]
    ee: NDArray[np.float64]
    obj: NDArray[np.float64]
    assist: NDArray[np.float64]
    probs: NDArray[np.float64]
    applied: NDArray[np.float64]
    phases: NDArray[np.float64]
    scalars: NDArray[np.float64]
    rewards: NDArray[np.float64]


def new_buffers(n: int, n_guides: int, weights: RewardWeights) -> StepBuffers:
    """Zeroed buffers for ``n`` copies of an env with ``n_guides`` guides."""
    return StepBuffers(
        np.zeros((n, 3)), np.ones(n, np.uint8), np.array(weights, dtype=np.float64),
        np.zeros((n, 3)), np.zeros(n), np.zeros(n, np.int64), np.zeros(n, np.bool_), np.zeros(n, np.int64),
        np.zeros(n, np.int64), np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.zeros(n),
        np.zeros(n, np.int64), np.zeros((n, OBS_SIZE), np.float32),
        np.zeros((n, OBS_SIZE), np.float32), np.zeros((n, 3)), np.zeros((n, 3)),
        np.zeros((n, 3)), np.zeros((n, n_guides)), np.zeros((n, n_guides)),
        np.zeros((n, n_guides)), np.zeros((n, N_SCALARS)), np.zeros((n, N_REWARDS)),
    )  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def clip_action(i: int, b: StepBuffers) -> None:
    """Clip copy i's action to [-1, 1], scale it to newtons into ``force``, ‖a‖² into ``effort``."""
    a0 = min(max(b.actions[i, 0], -1.0), 1.0)
    a1 = min(max(b.actions[i, 1], -1.0), 1.0)
    a2 = min(max(b.actions[i, 2], -1.0), 1.0)
    f = b.weights[W_MAX_FORCE]
    b.force[i, 0] = a0 * f
    b.force[i, 1] = a1 * f
    b.force[i, 2] = a2 * f
    b.effort[i] = a0 * a0 + a1 * a1 + a2 * a2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def observe_row(i: int, item: BatchItem, b: StepBuffers) -> None:
    """Observe copy i's current state into its rows: observation, positions, guides, scalars."""
    a = item.observe_args
    observe(a)
    out = item.outputs
    x, o, ob, m = a.x, a.obj, a.obs, a.out
    for r in range(ob.shape[0]):
        b.obs[i, r] = ob[r]
    for r in range(3):
        b.ee[i, r] = x[r]
        b.obj[i, r] = o[r]
        b.assist[i, r] = out.vector[r]
    for g in range(out.guide.shape[0]):
        b.probs[i, g] = out.guide[g, G_P]
        b.applied[i, g] = out.guide[g, G_W]
        b.phases[i, g] = out.guide[g, G_PHASE]
    s = b.scalars
    s[i, S_TRACKING] = m[O_TRACKING]
    s[i, S_TO_GO] = m[O_TO_GO]
    s[i, S_SUCCESS] = m[O_SUCCESS]
    s[i, S_GOAL_DIST] = m[O_GOAL_DIST]
    s[i, S_LYAPUNOV] = out.energy[E_LYAPUNOV]
    s[i, S_ENERGY] = out.energy[E_STORAGE]
    s[i, S_TANK] = out.energy[E_TANK]
    s[i, S_SATURATED] = out.vector[V_SATURATED]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def finish_row(i: int, error: bool, b: StepBuffers) -> None:
    """Progress, success and the reward terms of copy i (the env's Rewards section).

    Progress is the decrease of the path still to go (``S_TO_GO + S_TRACKING``), zero on a
    physics error (the copy restarted from home); success needs no physics error.
    """
    s, w, rw = b.scalars, b.weights, b.rewards
    remaining = s[i, S_TO_GO] + s[i, S_TRACKING]
    progress = 0.0 if error else b.to_go[i] - remaining
    b.to_go[i] = remaining
    success = (not error) and s[i, S_SUCCESS] != 0.0
    b.success[i] = success
    rw[i, R_PROGRESS] = w[W_PROGRESS] * progress
    rw[i, R_SUCCESS] = w[W_SUCCESS] if success else 0.0
    rw[i, R_COLLISION] = -w[W_COLLISION] * b.events[i] - (w[W_CONTACT] if b.collided[i] else 0.0)
    rw[i, R_EFFORT] = -w[W_EFFORT] * b.effort[i]
    rw[i, R_TOTAL] = 0.0 + rw[i, R_PROGRESS] + rw[i, R_SUCCESS] + rw[i, R_COLLISION] + rw[i, R_EFFORT]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def after_physics(
    i: int, item: BatchItem, new: int, touched: bool, total: int, b: StepBuffers
) -> None:
    """Everything of copy i's step after its physics: observe, detect an error, reward."""
    observe_row(i, item, b)
    b.events[i] = new
    b.collided[i] = touched
    b.warnings[i] = total
    # MuJoCo checks every state; a bad one raises a warning counter (and MuJoCo resets the
    # data), so a rise in the counters is the physics error.
    error = total > b.prev_warnings[i]
    b.prev_warnings[i] = total
    b.error[i] = error
    b.n_collisions[i] += new
    if not error:
        for r in range(b.obs.shape[1]):
            b.last_obs[i, r] = b.obs[i, r]
    finish_row(i, error, b)


@njit(cache=True, nogil=True, error_model="numpy")
def step_batch(items: Any, lo: int, hi: int, n_steps: int, b: StepBuffers) -> int:
    """Step the active copies ``lo`` to ``hi - 1`` for ``n_steps`` physics steps each.

    Returns how many of them hit a physics error, so the caller's common path (none did)
    costs no array operation.
    """
    errors = 0
    for i in range(lo, hi):
        if not b.active[i]:
            continue
        item = items[i]
        loop = item.loop
        clip_action(i, b)
        for r in range(3):
            loop.io.force[r] = b.force[i, r]
        new, touched, total = simulate_compiled(n_steps, loop)
        after_physics(i, item, new, touched, total, b)
        if b.error[i]:
            errors += 1
    return errors


@njit(cache=True, error_model="numpy")
def begin_row(i: int, item: BatchItem, contact: bool, warnings: int, b: StepBuffers) -> None:
    """Start copy i's episode counters on its reset state (no step, no reward)."""
    observe_row(i, item, b)
    for r in range(3):
        b.force[i, r] = 0.0
    b.effort[i] = 0.0
    b.events[i] = 0
    b.collided[i] = contact
    b.warnings[i] = warnings
    b.prev_warnings[i] = warnings
    b.error[i] = False
    b.success[i] = False
    b.n_collisions[i] = 0
    b.to_go[i] = b.scalars[i, S_TO_GO] + b.scalars[i, S_TRACKING]
    for r in range(b.obs.shape[1]):
        b.last_obs[i, r] = b.obs[i, r]
    for r in range(b.rewards.shape[1]):
        b.rewards[i, r] = 0.0


@njit(cache=True, error_model="numpy")
def recover_row(i: int, item: BatchItem, warnings: int, b: StepBuffers) -> None:
    """Copy i restarted from home after a physics error: report the restarted state.

    The observation returned for the step is the last good one; the info, the restarted
    state's; the new state becomes the last good observation; no progress, no success.
    """
    reported = b.last_obs[i].copy()
    observe_row(i, item, b)
    b.prev_warnings[i] = warnings
    for r in range(b.obs.shape[1]):
        b.last_obs[i, r] = b.obs[i, r]
        b.obs[i, r] = reported[r]
    finish_row(i, True, b)


_NO_ERRORS = np.zeros(0, np.intp)


def _slices(n: int, k: int) -> list[tuple[int, int]]:
    """``k`` contiguous slices of ``n`` copies, as even as they come."""
    edges = np.linspace(0, n, k + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


class StepCore:
    """The step of ``len(copies)`` copies through one set of buffers (module docstring).

    ``copies`` meet :class:`Simulated` and share their kwargs (tasks, guides, reward
    weights). ``num_threads`` threads step contiguous slices of the compiled copies; None
    lets a :class:`~pvf_gym.envs.threads.ThreadChooser` pick between one thread and one per
    core (at most one per copy) by timing the steps.
    """

    def __init__(
        self,
        copies: Sequence[Simulated],
        tasks: Sequence[str],
        n_guides: int,
        weights: RewardWeights,
        num_threads: int | None = 1,
    ) -> None:
        self.copies = list(copies)
        n = len(self.copies)
        self.n = n
        self.weights = weights
        self.buffers = new_buffers(n, n_guides, weights)
        self.task = np.full(n, tasks[0], dtype=object)
        self.goal = np.zeros((n, 3))
        self.warning_texts = np.full(n, "", dtype=object)
        b = self.buffers
        # Each copy's rows of the info buffers as views, made once: info(i) copies them.
        self._rows = [
            (b.ee[i], self.goal[i], b.probs[i], b.applied[i], b.phases[i], b.force[i],
             b.assist[i], b.obj[i], b.scalars[i], b.rewards[i])
            for i in range(n)
        ]  # fmt: skip
        self._items = {t: [c.kernel_arguments(t) for c in self.copies] for t in tasks}
        self._current = [self._items[tasks[0]][i] for i in range(n)]
        self._compiled = np.array([c.compiled for c in self.copies], dtype=np.bool_)
        self._python_rows = np.flatnonzero(~self._compiled)
        self._catcher = WarningCatcher()
        self._all_active = True
        self._texts_set = False
        self._kernel: Any = None
        if self._compiled.all():
            self._batch = List(self._current)
            self._kernel = bound_entry_point(step_batch, (self._batch, 0, n, 1, self.buffers))
        most = min(os.cpu_count() or 1, n) if num_threads is None else min(int(num_threads), n)
        if self._kernel is None:
            most = 1  # the Python loop holds the GIL: threads cannot overlap it
        candidates = (1, most) if num_threads is None else (most,)
        self.threads = ThreadChooser(candidates)
        self._slices = {k: _slices(n, k) for k in self.threads.candidates}
        top = max(self.threads.candidates)
        self._pool = ThreadPoolExecutor(top - 1) if top > 1 else None

    # ------------------------------------------------------------------ episodes
    def begin(self, i: int) -> None:
        """Copy i was just reset: start its episode's counters on its state."""
        task, goal, contact, warnings = self.copies[i].episode_start()
        item = self._items[task][i]
        self._current[i] = item
        if self._kernel is not None:
            self._batch[i] = item
        self.task[i] = task
        self.goal[i] = goal
        self.warning_texts[i] = ""
        begin_row(i, item, contact, warnings, self.buffers)

    # ------------------------------------------------------------------ steps
    def step(self, n_steps: int, active: NDArray[np.bool_] | None = None) -> NDArray[np.intp]:
        """Step the active copies (all by default) on the actions in ``buffers.actions``.

        Returns the indices of the copies that hit a physics error; those were restarted
        from home and report it (see :func:`recover_row`).
        """
        b = self.buffers
        # The common path (every copy active, no physics error) runs no array operation:
        # on this project's machines one small numpy call costs about a microsecond.
        if active is not None:
            b.active[:] = active
            self._all_active = False
        elif not self._all_active:
            b.active[:] = 1
            self._all_active = True
        if self._texts_set:
            self.warning_texts[:] = ""
            self._texts_set = False
        with self._catcher:
            if self._kernel is not None:
                k = self.threads.next()
                start = time.perf_counter()
                slices = self._slices[k]
                pending = [
                    self._pool.submit(self._kernel, self._batch, lo, hi, n_steps, b)
                    for lo, hi in slices[1:]
                ] if self._pool is not None else []  # fmt: skip
                n_errors = self._kernel(self._batch, *slices[0], n_steps, b)
                for done in pending:
                    n_errors += done.result()
                self.threads.record(k, time.perf_counter() - start)
            else:
                for i in range(self.n):
                    if b.active[i]:
                        self._step_in_python(i)
                n_errors = int(np.count_nonzero(b.error & (b.active != 0)))
        text = self._catcher.take()
        if not n_errors:
            return _NO_ERRORS
        errors = np.flatnonzero(b.error & (b.active != 0))
        self._texts_set = True
        for i in errors:
            # One error in the batch: the warning hook's text is that copy's; more than one:
            # each copy's own counters in MuJoCo's words.
            self.warning_texts[i] = (
                text if len(errors) == 1 and text else self.copies[i].warning_text()
            )
            warnings = self.copies[i].restart_from_home()
            recover_row(int(i), self._current[i], warnings, b)
        return errors

    def _step_in_python(self, i: int) -> None:
        """Copy i's step with the Python physics loop (guides without a compiled form)."""
        b = self.buffers
        clip_action(i, b)
        new, touched, total = self.copies[i].simulate_in_python(b.force[i])
        after_physics(i, self._current[i], new, touched, total, b)

    # ------------------------------------------------------------------ info
    def info(self, i: int | None = None) -> dict[str, Any]:
        """The documented ``info`` of copy i (Python values), or of all copies (arrays).

        The one owner of the info layout: the single env returns ``info(0)``, the vector
        env ``info()`` (Gymnasium's vector format, masks added there).
        """
        b, s, rw = self.buffers, self.buffers.scalars, self.buffers.rewards
        if i is None:
            return {
                "ee_position": b.ee.copy(), "goal_position": self.goal.copy(),
                "task": self.task.copy(), "tracking_error": s[:, S_TRACKING].copy(),
                "collision": b.collided.copy(), "n_collisions": b.n_collisions.copy(),
                "guide_probabilities": b.probs.copy(), "guide_weights": b.applied.copy(),
                "guide_phases": b.phases.copy(), "operator_force": b.force.copy(),
                "assistance_force": b.assist.copy(), "success": b.success.copy(),
                "lyapunov": s[:, S_LYAPUNOV].copy(), "energy": s[:, S_ENERGY].copy(),
                "tank_energy": s[:, S_TANK].copy(), "physics_error": b.error.copy(),
                "physics_warning": self.warning_texts.copy(), "object_position": b.obj.copy(),
                "distance_to_goal": s[:, S_GOAL_DIST].copy(),
                "torque_saturated": s[:, S_SATURATED] != 0.0,
                **{key: rw[:, c].copy() for c, key in enumerate(REWARD_KEYS)},
            }  # fmt: skip
        ee, goal, probs, applied, phases, force, assist, obj, scalars, rewards = self._rows[i]
        row = scalars.tolist()
        r = rewards.tolist()
        return {
            "ee_position": ee.copy(), "goal_position": goal.copy(), "task": self.task[i],
            "tracking_error": row[S_TRACKING], "collision": bool(b.collided[i]),
            "n_collisions": int(b.n_collisions[i]), "guide_probabilities": probs.copy(),
            "guide_weights": applied.copy(), "guide_phases": phases.copy(),
            "operator_force": force.copy(), "assistance_force": assist.copy(),
            "success": bool(b.success[i]), "lyapunov": row[S_LYAPUNOV],
            "energy": row[S_ENERGY], "tank_energy": row[S_TANK],
            "physics_error": bool(b.error[i]), "physics_warning": self.warning_texts[i],
            "object_position": obj.copy(), "distance_to_goal": row[S_GOAL_DIST],
            "torque_saturated": row[S_SATURATED] != 0.0,
            **dict(zip(REWARD_KEYS, r, strict=False)),
        }  # fmt: skip

    def copy_from(self, other: StepCore) -> None:
        """Take ``other``'s episode state (a core over copies built with the same kwargs)."""
        for mine, theirs in zip(self.buffers, other.buffers, strict=True):
            np.copyto(mine, theirs)
        self.goal[:] = other.goal
        self.task[:] = other.task
        self.warning_texts[:] = other.warning_texts
        for i, task in enumerate(self.task):
            self._current[i] = self._items[task][i]
            if self._kernel is not None:
                self._batch[i] = self._current[i]

    def close(self) -> None:
        """Stop the thread pool."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
