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
from pvf_gym.envs.lazy_info import InfoBuilders, LazyInfo, compile_builders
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

# Columns of the ``scalars`` group of a copy's row (see the layout below).
S_TRACKING, S_TO_GO, S_SUCCESS, S_GOAL_DIST, S_LYAPUNOV, S_ENERGY, S_TANK, S_SATURATED = range(8)
N_SCALARS = 8

# Columns of the ``rewards`` group: the four documented terms and their sum.
R_PROGRESS, R_SUCCESS, R_COLLISION, R_EFFORT, R_TOTAL = range(5)
N_REWARDS = 5
REWARD_KEYS = ("reward_progress", "reward_success", "reward_collision", "reward_effort")

# Columns of the ``weights`` group: the reward weights and the force scale (equal in every row).
W_PROGRESS, W_SUCCESS, W_COLLISION, W_CONTACT, W_EFFORT, W_MAX_FORCE = range(6)
N_WEIGHTS = 6

# The layout of StepCore.rows: one float64 row per copy holds every per-copy value a step
# reads or writes (counts and flags as exact small floats), so the compiled step unboxes one
# array instead of one per value (a numba call pays about 0.13 µs per array argument). The
# first column of each group; the guides' three groups (probabilities, applied weights,
# phases, n_guides columns each) follow C_GUIDES.
C_ACTION = 0  # (3) the raw action, written by the env before the step
C_ACTIVE = 3  # 1 to step the copy
C_FORCE = 4  # (3) the clipped action in newtons
C_EFFORT = 7  # ‖clipped action‖²
C_EVENTS = 8  # new collision events of the step
C_COLLIDED = 9  # any contact during the step
C_WARNINGS = 10  # MuJoCo's warning count after the step
C_PREV_WARNINGS = 11  # ... before it (carried across steps)
C_ERROR = 12  # a physics error in the step
C_SUCCESS = 13
C_TO_GO = 14  # path still to go at the last step, m (carried across steps)
C_N_COLLISIONS = 15  # collision events since reset
C_EE = 16  # (3) wrist position
C_OBJ = 19  # (3) object position
C_ASSIST = 22  # (3) assistance force
C_GOAL = 25  # (3) the episode's goal
C_SCALARS = 28  # (N_SCALARS) the S_* columns
C_REWARDS = C_SCALARS + N_SCALARS  # (N_REWARDS) the R_* columns
C_WEIGHTS = C_REWARDS + N_REWARDS  # (N_WEIGHTS) the W_* columns
C_GUIDES = C_WEIGHTS + N_WEIGHTS


def row_width(n_guides: int) -> int:
    """Columns of a copy's row for an env with ``n_guides`` guides."""
    return C_GUIDES + 3 * n_guides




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

    def episode_start(self) -> tuple[str, NDArray[np.float64], bool, int, str]:
        """The episode its last reset began: task, goal, contact at the start, warning count,
        assistance mode."""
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


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def clip_action(i: int, rows: NDArray[np.float64]) -> None:
    """Clip copy i's action to [-1, 1], scale it to newtons into its force, ‖a‖² into effort."""
    a0 = min(max(rows[i, C_ACTION], -1.0), 1.0)
    a1 = min(max(rows[i, C_ACTION + 1], -1.0), 1.0)
    a2 = min(max(rows[i, C_ACTION + 2], -1.0), 1.0)
    f = rows[i, C_WEIGHTS + W_MAX_FORCE]
    rows[i, C_FORCE] = a0 * f
    rows[i, C_FORCE + 1] = a1 * f
    rows[i, C_FORCE + 2] = a2 * f
    rows[i, C_EFFORT] = a0 * a0 + a1 * a1 + a2 * a2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def observe_row(
    i: int, item: BatchItem, rows: NDArray[np.float64], obs: NDArray[np.float32]
) -> None:
    """Observe copy i's current state into its rows: observation, positions, guides, scalars."""
    a = item.observe_args
    observe(a)
    out = item.outputs
    x, o, ob, m = a.x, a.obj, a.obs, a.out
    for r in range(ob.shape[0]):
        obs[0, i, r] = ob[r]
    for r in range(3):
        rows[i, C_EE + r] = x[r]
        rows[i, C_OBJ + r] = o[r]
        rows[i, C_ASSIST + r] = out.vector[r]
    n_guides = out.guide.shape[0]
    for g in range(n_guides):
        rows[i, C_GUIDES + g] = out.guide[g, G_P]
        rows[i, C_GUIDES + n_guides + g] = out.guide[g, G_W]
        rows[i, C_GUIDES + 2 * n_guides + g] = out.guide[g, G_PHASE]
    rows[i, C_SCALARS + S_TRACKING] = m[O_TRACKING]
    rows[i, C_SCALARS + S_TO_GO] = m[O_TO_GO]
    rows[i, C_SCALARS + S_SUCCESS] = m[O_SUCCESS]
    rows[i, C_SCALARS + S_GOAL_DIST] = m[O_GOAL_DIST]
    rows[i, C_SCALARS + S_LYAPUNOV] = out.energy[E_LYAPUNOV]
    rows[i, C_SCALARS + S_ENERGY] = out.energy[E_STORAGE]
    rows[i, C_SCALARS + S_TANK] = out.energy[E_TANK]
    rows[i, C_SCALARS + S_SATURATED] = out.vector[V_SATURATED]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def finish_row(i: int, error: bool, rows: NDArray[np.float64]) -> None:
    """Progress, success and the reward terms of copy i (the env's Rewards section).

    Progress is the decrease of the path still to go (``S_TO_GO + S_TRACKING``), zero on a
    physics error (the copy restarted from home); success needs no physics error.
    """
    s, w, rw = C_SCALARS, C_WEIGHTS, C_REWARDS
    remaining = rows[i, s + S_TO_GO] + rows[i, s + S_TRACKING]
    progress = 0.0 if error else rows[i, C_TO_GO] - remaining
    rows[i, C_TO_GO] = remaining
    success = (not error) and rows[i, s + S_SUCCESS] != 0.0
    rows[i, C_SUCCESS] = 1.0 if success else 0.0
    p = rows[i, w + W_PROGRESS] * progress
    b = rows[i, w + W_SUCCESS] if success else 0.0
    c = -rows[i, w + W_COLLISION] * rows[i, C_EVENTS] - (
        rows[i, w + W_CONTACT] if rows[i, C_COLLIDED] != 0.0 else 0.0
    )
    e = -rows[i, w + W_EFFORT] * rows[i, C_EFFORT]
    rows[i, rw + R_PROGRESS] = p
    rows[i, rw + R_SUCCESS] = b
    rows[i, rw + R_COLLISION] = c
    rows[i, rw + R_EFFORT] = e
    rows[i, rw + R_TOTAL] = 0.0 + p + b + c + e


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def after_physics(
    i: int,
    item: BatchItem,
    new: int,
    touched: bool,
    total: int,
    rows: NDArray[np.float64],
    obs: NDArray[np.float32],
) -> None:
    """Everything of copy i's step after its physics: observe, detect an error, reward."""
    observe_row(i, item, rows, obs)
    rows[i, C_EVENTS] = new
    rows[i, C_COLLIDED] = 1.0 if touched else 0.0
    rows[i, C_WARNINGS] = total
    # MuJoCo checks every state; a bad one raises a warning counter (and MuJoCo resets the
    # data), so a rise in the counters is the physics error.
    error = total > rows[i, C_PREV_WARNINGS]
    rows[i, C_PREV_WARNINGS] = total
    rows[i, C_ERROR] = 1.0 if error else 0.0
    rows[i, C_N_COLLISIONS] += new
    if not error:
        for r in range(obs.shape[2]):
            obs[1, i, r] = obs[0, i, r]
    finish_row(i, error, rows)


@njit(cache=True, nogil=True, error_model="numpy")
def step_batch(
    items: Any, lo: int, hi: int, n_steps: int, rows: NDArray[np.float64], obs: NDArray[np.float32]
) -> int:
    """Step the active copies ``lo`` to ``hi - 1`` for ``n_steps`` physics steps each.

    ``rows`` is ``StepCore.rows``, ``obs`` ``StepCore.observations``. Returns how
    many of the copies hit a physics error, so the caller's common path (none did) costs no
    array operation.
    """
    errors = 0
    # Iterating the typed List borrows each item; ``items[i]`` would copy it and count a
    # reference to each of its ~60 arrays, about 1 µs per copy and step.
    i = -1
    for item in items:
        i += 1
        if i < lo or rows[i, C_ACTIVE] == 0.0:
            continue
        if i >= hi:
            break
        loop = item.loop
        clip_action(i, rows)
        for r in range(3):
            loop.io.force[r] = rows[i, C_FORCE + r]
        new, touched, total = simulate_compiled(n_steps, loop)
        after_physics(i, item, new, touched, total, rows, obs)
        if rows[i, C_ERROR] != 0.0:
            errors += 1
    return errors


@njit(cache=True, error_model="numpy")
def begin_row(
    i: int,
    item: BatchItem,
    contact: bool,
    warnings: int,
    rows: NDArray[np.float64],
    obs: NDArray[np.float32],
) -> None:
    """Start copy i's episode counters on its reset state (no step, no reward)."""
    observe_row(i, item, rows, obs)
    for r in range(3):
        rows[i, C_FORCE + r] = 0.0
    rows[i, C_EFFORT] = 0.0
    rows[i, C_EVENTS] = 0.0
    rows[i, C_COLLIDED] = 1.0 if contact else 0.0
    rows[i, C_WARNINGS] = warnings
    rows[i, C_PREV_WARNINGS] = warnings
    rows[i, C_ERROR] = 0.0
    rows[i, C_SUCCESS] = 0.0
    rows[i, C_N_COLLISIONS] = 0.0
    rows[i, C_TO_GO] = rows[i, C_SCALARS + S_TO_GO] + rows[i, C_SCALARS + S_TRACKING]
    for r in range(obs.shape[2]):
        obs[1, i, r] = obs[0, i, r]
    for r in range(N_REWARDS):
        rows[i, C_REWARDS + r] = 0.0


@njit(cache=True, error_model="numpy")
def recover_row(
    i: int, item: BatchItem, warnings: int, rows: NDArray[np.float64], obs: NDArray[np.float32]
) -> None:
    """Copy i restarted from home after a physics error: report the restarted state.

    The observation returned for the step is the last good one; the info, the restarted
    state's; the new state becomes the last good observation; no progress, no success.
    """
    reported = obs[1, i].copy()
    observe_row(i, item, rows, obs)
    rows[i, C_PREV_WARNINGS] = warnings
    for r in range(obs.shape[2]):
        obs[1, i, r] = obs[0, i, r]
        obs[0, i, r] = reported[r]
    finish_row(i, True, rows)


def _columns(n_guides: int) -> dict[str, tuple[str, int, int]]:
    """Each info key's kind and columns of a row (``"task"``, ``"assistance"`` and
    ``"warning"`` are not in it).

    Kinds: ``"vector"`` an array of the columns ``[a, b)``, ``"float"``, ``"flag"`` (bool)
    and ``"count"`` (int) the value of column ``a``.
    """
    g, s, r = n_guides, C_SCALARS, C_REWARDS
    vector = lambda a, n: ("vector", a, a + n)  # noqa: E731
    one = lambda kind, a: (kind, a, a + 1)  # noqa: E731
    return {
        "ee_position": vector(C_EE, 3), "goal_position": vector(C_GOAL, 3), "task": ("task", 0, 0),
        "assistance": ("mode", 0, 0),
        "tracking_error": one("float", s + S_TRACKING), "collision": one("flag", C_COLLIDED),
        "n_collisions": one("count", C_N_COLLISIONS),
        "guide_probabilities": vector(C_GUIDES, g), "guide_weights": vector(C_GUIDES + g, g),
        "guide_phases": vector(C_GUIDES + 2 * g, g), "operator_force": vector(C_FORCE, 3),
        "assistance_force": vector(C_ASSIST, 3), "success": one("flag", C_SUCCESS),
        "lyapunov": one("float", s + S_LYAPUNOV), "energy": one("float", s + S_ENERGY),
        "tank_energy": one("float", s + S_TANK), "physics_error": one("flag", C_ERROR),
        "physics_warning": ("warning", 0, 0), "object_position": vector(C_OBJ, 3),
        "distance_to_goal": one("float", s + S_GOAL_DIST),
        "torque_saturated": one("flag", s + S_SATURATED),
        **{key: one("float", r + c) for c, key in enumerate(REWARD_KEYS)},
    }  # fmt: skip


INFO_KEYS = tuple(_columns(1))
"""The keys of ``info``, in the order the single and the vector env give them."""


_COPY_KINDS = {
    "vector": "row[{a}:{b}]", "float": "float(v[{a}])", "flag": "bool(v[{a}] != 0.0)",
    "count": "int(v[{a}])", "task": "task", "mode": "mode", "warning": "text",
}  # fmt: skip
"""One copy's info value of each kind, from its row (``v``: the row, or its ``tolist()`` when
every key is built): Python floats, bools and ints, as Gymnasium's MuJoCo envs give them,
and a float64 array per vector, a view of the info's own snapshot (so no later step can
change it; making the view costs what copying it would, the copy would add as much again)."""

_BATCH_KINDS = {
    "vector": "rows[:, {a}:{b}].copy()", "float": "rows[:, {a}].copy()",
    "flag": "rows[:, {a}] != 0.0", "count": "rows[:, {a}].astype(np.int64)", "task": "tasks",
    "mode": "modes", "warning": "texts", "mask": "mask",
}  # fmt: skip
"""Every copy's info value of each kind: one contiguous array over the copies (Gymnasium's
vector format), float64 for vectors and floats, bool for flags, int64 for counts, object
for the three strings; ``"mask"`` is a ``_key`` entry of the vector format, the step's mask."""


def copy_info(n_guides: int) -> InfoBuilders:
    """One copy's info from its snapshot ``(row, task, assistance mode, warning text)``."""
    columns = _columns(n_guides).items()
    plan = [(key, _COPY_KINDS[kind].format(a=a, b=b)) for key, (kind, a, b) in columns]
    return compile_builders(
        plan,
        "row, task, mode, text = snap; v = row",
        "row, task, mode, text = snap; v = row.tolist()",
        {},
    )


def batch_info(n_guides: int, masks: bool) -> InfoBuilders:
    """Every copy's info from the snapshot ``(rows, tasks, modes, warning texts, mask)``; with
    ``masks``, each key followed by its ``_key`` mask, as Gymnasium's vector envs give it."""
    columns = _columns(n_guides).items()
    plan = [(key, _BATCH_KINDS[kind].format(a=a, b=b)) for key, (kind, a, b) in columns]
    if masks:
        plan = [e for p in plan for e in (p, (f"_{p[0]}", "mask"))]
    prelude = "rows, tasks, modes, texts, mask = snap"
    return compile_builders(plan, prelude, prelude, {"np": np})


_NO_ERRORS = np.zeros(0, np.intp)


def _slices(n: int, k: int) -> list[tuple[int, int]]:
    """``k`` contiguous slices of ``n`` copies, as even as they come."""
    edges = np.linspace(0, n, k + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


class StepCore:
    """The step of ``len(copies)`` copies through one row per copy (module docstring).

    ``copies`` meet :class:`Simulated` and share their kwargs (tasks, guides, reward
    weights). ``num_threads`` threads step contiguous slices of the compiled copies; None
    lets a :class:`~pvf_gym.envs.threads.ThreadChooser` pick between one thread and one per
    core (at most one per copy) by timing the steps.

    The state of a step is two arrays: ``rows`` (n, :func:`row_width`) float64, the
    ``C_*`` columns, and ``observations`` (2, n, OBS_SIZE) float32, the observation of
    the last step and the last good one. ``actions``, ``obs`` and ``rewards`` are views of
    them.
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
        self.n_guides = int(n_guides)
        self.rows = np.zeros((n, row_width(self.n_guides)))
        self.rows[:, C_ACTIVE] = 1.0
        self.rows[:, C_WEIGHTS : C_WEIGHTS + N_WEIGHTS] = np.array(weights, dtype=np.float64)
        self.observations = np.zeros((2, n, OBS_SIZE), np.float32)
        self.actions = self.rows[:, C_ACTION : C_ACTION + 3]
        self.obs = self.observations[0]
        self.rewards = self.rows[:, C_REWARDS : C_REWARDS + N_REWARDS]
        self.task = np.full(n, tasks[0], dtype=object)
        self.assistance = np.full(n, "none", dtype=object)
        self.warning_texts = np.full(n, "", dtype=object)
        self._copy_info = copy_info(self.n_guides)
        self._batch_info = batch_info(self.n_guides, masks=False)
        self._masked_info = batch_info(self.n_guides, masks=True)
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
            self._kernel = bound_entry_point(
                step_batch, (self._batch, 0, n, 1, self.rows, self.observations)
            )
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
        task, goal, contact, warnings, mode = self.copies[i].episode_start()
        item = self._items[task][i]
        self._current[i] = item
        if self._kernel is not None:
            self._batch[i] = item
        self.task[i] = task
        self.assistance[i] = mode
        self.rows[i, C_GOAL : C_GOAL + 3] = goal
        self.warning_texts[i] = ""
        begin_row(i, item, contact, warnings, self.rows, self.observations)

    # ------------------------------------------------------------------ steps
    def step(self, n_steps: int, active: NDArray[np.bool_] | None = None) -> NDArray[np.intp]:
        """Step the active copies (all by default) on the actions in ``actions``.

        Returns the indices of the copies that hit a physics error; those were restarted
        from home and report it (see :func:`recover_row`).
        """
        rows = self.rows
        # The common path (every copy active, no physics error) runs no array operation:
        # on this project's machines one small numpy call costs about a microsecond.
        if active is not None:
            rows[:, C_ACTIVE] = active
            self._all_active = False
        elif not self._all_active:
            rows[:, C_ACTIVE] = 1.0
            self._all_active = True
        if self._texts_set:
            self.warning_texts[:] = ""
            self._texts_set = False
        with self._catcher:
            if self._kernel is None:
                for i in range(self.n):
                    if rows[i, C_ACTIVE]:
                        self._step_in_python(i)
                n_errors = int(np.count_nonzero(rows[:, C_ERROR] * rows[:, C_ACTIVE]))
            elif self._pool is None:
                # One thread: nothing to choose, so nothing to time.
                n_errors = self._kernel(self._batch, 0, self.n, n_steps, rows, self.observations)
            else:
                n_errors = self._step_on_threads(n_steps)
        text = self._catcher.take()
        if not n_errors:
            return _NO_ERRORS
        errors = np.flatnonzero(rows[:, C_ERROR] * rows[:, C_ACTIVE])
        self._texts_set = True
        for i in errors:
            # One error in the batch: the warning hook's text is that copy's; more than one:
            # each copy's own counters in MuJoCo's words.
            self.warning_texts[i] = (
                text if len(errors) == 1 and text else self.copies[i].warning_text()
            )
            warnings = self.copies[i].restart_from_home()
            recover_row(int(i), self._current[i], warnings, rows, self.observations)
        return errors

    def _step_on_threads(self, n_steps: int) -> int:
        """The compiled step on the thread count the chooser picks, timed for it."""
        k = self.threads.next()
        start = time.perf_counter()
        slices = self._slices[k]
        assert self._pool is not None
        pending = [
            self._pool.submit(self._kernel, self._batch, lo, hi, n_steps, self.rows, self.observations)
            for lo, hi in slices[1:]
        ]  # fmt: skip
        n_errors = int(self._kernel(self._batch, *slices[0], n_steps, self.rows, self.observations))
        for done in pending:
            n_errors += done.result()
        self.threads.record(k, time.perf_counter() - start)
        return n_errors

    def _step_in_python(self, i: int) -> None:
        """Copy i's step with the Python physics loop (guides without a compiled form)."""
        rows = self.rows
        clip_action(i, rows)
        new, touched, total = self.copies[i].simulate_in_python(rows[i, C_FORCE : C_FORCE + 3])
        after_physics(i, self._current[i], new, touched, total, rows, self.observations)

    def terminated(self) -> NDArray[np.bool_]:
        """Which copies' last step ended their episode: success or a physics error."""
        return (self.rows[:, C_SUCCESS] + self.rows[:, C_ERROR]) != 0.0

    # ------------------------------------------------------------------ info
    def info(self, i: int | None = None) -> LazyInfo:
        """The documented ``info`` of copy i (Python values), or of all copies (arrays).

        The one owner of the info layout (:data:`INFO_KEYS`, :func:`copy_info`,
        :func:`batch_info`): the single env returns ``info(0)``, the vector env
        :meth:`info_with_masks`. A :class:`~pvf_gym.envs.lazy_info.LazyInfo` over a snapshot
        of the rows taken now: one array copy per step, each value built when first read.
        """
        if i is None:
            return LazyInfo(*self._batch_info, self._batch_snapshot(None))
        snapshot = (self.rows[i].copy(), self.task[i], self.assistance[i], self.warning_texts[i])
        return LazyInfo(*self._copy_info, snapshot)

    def info_with_masks(self, mask: NDArray[np.bool_]) -> LazyInfo:
        """Every copy's info in Gymnasium's vector format: each key followed by ``_key``,
        whose value is ``mask`` (one array for every key)."""
        return LazyInfo(*self._masked_info, self._batch_snapshot(mask))

    def _batch_snapshot(self, mask: NDArray[np.bool_] | None) -> tuple[Any, ...]:
        texts = self.warning_texts.copy()
        return (self.rows.copy(), self.task.copy(), self.assistance.copy(), texts, mask)

    def copy_from(self, other: StepCore) -> None:
        """Take ``other``'s episode state (a core over copies built with the same kwargs)."""
        np.copyto(self.rows, other.rows)
        np.copyto(self.observations, other.observations)
        self.task[:] = other.task
        self.assistance[:] = other.assistance
        self.warning_texts[:] = other.warning_texts
        self._all_active = bool(self.rows[:, C_ACTIVE].all())
        for i, task in enumerate(self.task):
            self._current[i] = self._items[task][i]
            if self._kernel is not None:
                self._batch[i] = self._current[i]

    def close(self) -> None:
        """Stop the thread pool."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
