"""The native batched vector env: N copies of ``Cupboard-v0`` stepped in one compiled call.

``gym.make_vec("pvf_gym/Cupboard-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds a :class:`CupboardVectorEnv`. Each copy is a full
:class:`~pvf_gym.envs.cupboard.CupboardEnv` with its own ``MjData`` and controller, used
as it is for construction and ``reset``. A step does in one numba call, with the GIL
released and the copies spread over threads, what ``CupboardEnv.step`` does
in compiled code for each copy: the ``frame_skip`` physics steps with the controller
(:func:`~pvf_gym.envs.physics.simulate_compiled`), the observation kernel
(:func:`~pvf_gym.envs.observe.observe`), and copying out everything ``info`` reports.
Rewards, success, termination and truncation are then computed for all copies at once
with numpy, in the same floating-point operations as the single env, so observations,
rewards and info are bit for bit those of N single envs stepped alone
(``tests/test_vector.py`` holds them equal, physics errors included).

Threads: the kernel is compiled with ``nogil=True`` and takes a slice of the copies; the
env keeps ``num_threads - 1`` Python threads that each run one slice while the calling
thread runs the first, so the copies step on all cores at once. This is correct because
MuJoCo's functions are thread-safe on distinct ``mjData`` (here each copy even has its own
``mjModel``) and every array the kernel writes belongs to one copy or is one row of a
batch buffer. Plain threads rather than numba's ``prange``: measured here on the shared
2-core machine, prange's OpenMP barrier made a step of one or two copies 8x slower than a
single env whenever another process held a core, and its parfor pass dropped a store into
a copy's own array (numba 0.68).

**Autoreset: Gymnasium 1.x next-step mode** (``metadata["autoreset_mode"] ==
AutoresetMode.NEXT_STEP``, as ``SyncVectorEnv``'s default): the step on which copy i
terminates or truncates returns its last observation and info as they are; the next
``step`` call resets copy i instead of stepping it (its action is ignored) and returns the
reset observation and info, reward 0, ``terminated`` and ``truncated`` False. Truncation
comes after ``max_episode_steps`` steps (500 from the registration), as the single env's
``TimeLimit`` does. ``autoreset_mode=AutoresetMode.SAME_STEP`` instead resets a finished
copy within the same step and puts its last observation and info under ``final_obs`` and
``final_info`` (the SB3 adapter :mod:`agents.vector` uses that).

``info`` is Gymnasium's vector format: every key of the single env's ``info`` as an array
over the copies, with its ``_key`` mask. MuJoCo's warning texts (``physics_warning``) are
caught for the whole batch; when more than one copy hits a physics error in the same step,
each gets the text of its own warning counters instead (a single env would have the hook's
wording).

Limits: guide sets without a compiled form (a user-defined ``GuideSet``) and
``render_mode`` are refused, since the batch kernel has no Python fallback or viewer.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit
from numba.typed import List
from numpy.typing import NDArray

from pvf_gym.control.interface import (
    E_LYAPUNOV,
    E_STORAGE,
    E_TANK,
    G_P,
    G_PHASE,
    G_W,
    V_SATURATED,
)
from pvf_gym.envs.cupboard import CupboardEnv
from pvf_gym.envs.observe import O_GOAL_DIST, O_SUCCESS, O_TO_GO, O_TRACKING, observe
from pvf_gym.envs.physics import simulate_compiled
from pvf_gym.jit import bound_entry_point
from pvf_gym.scene.mujoco_log import WarningCatcher, counter_text

# Columns of the kernel's scalar output, per copy.
S_TRACKING, S_TO_GO, S_SUCCESS, S_GOAL_DIST, S_LYAPUNOV, S_ENERGY, S_TANK, S_SATURATED = range(8)
N_SCALARS = 8


class BatchItem(NamedTuple):
    """One copy's compiled-loop and observation arguments, bound once per copy and task.

    ``loop`` is what :func:`simulate_compiled` takes after ``n_steps``; ``view`` the
    observation kernel's arguments for the copy's current task (the reference path is the
    task's), whose entries 0, 4, 15 and 16 are the wrist position, the object position, the
    observation and the measures.
    """

    loop: tuple[Any, ...]
    observe_args: tuple[Any, ...]


@njit(cache=True, nogil=True, error_model="numpy")
def step_batch(
    items: Any,
    lo: int,
    hi: int,
    active: np.ndarray,
    force: np.ndarray,
    n_steps: int,
    events: np.ndarray,
    collided: np.ndarray,
    warnings: np.ndarray,
    obs: np.ndarray,
    ee: np.ndarray,
    obj: np.ndarray,
    assist: np.ndarray,
    probs: np.ndarray,
    weights: np.ndarray,
    phases: np.ndarray,
    scalars: np.ndarray,
) -> None:
    """Step copies ``lo`` to ``hi - 1`` that are ``active``, under ``force[i]`` (N); fill
    row i of each output. Compiled without the GIL: each thread of the env runs one slice."""
    for i in range(lo, hi):
        if not active[i]:
            continue
        item = items[i]
        mj, io, packed, params, robot, guides, state, out, work = item.loop
        for r in range(3):
            io.force[r] = force[i, r]
        new, touched, total = simulate_compiled(
            n_steps, mj, io, packed, params, robot, guides, state, out, work
        )
        events[i] = new
        collided[i] = touched
        warnings[i] = total
        v = item.observe_args
        observe(
            v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12],
            v[13], v[14], v[15], v[16],
        )  # fmt: skip
        x, o, ob, m = v[0], v[4], v[15], v[16]
        for r in range(ob.shape[0]):
            obs[i, r] = ob[r]
        for r in range(3):
            ee[i, r] = x[r]
            obj[i, r] = o[r]
            assist[i, r] = out.vector[r]
        for g in range(out.guide.shape[0]):
            probs[i, g] = out.guide[g, G_P]
            weights[i, g] = out.guide[g, G_W]
            phases[i, g] = out.guide[g, G_PHASE]
        scalars[i, S_TRACKING] = m[O_TRACKING]
        scalars[i, S_TO_GO] = m[O_TO_GO]
        scalars[i, S_SUCCESS] = m[O_SUCCESS]
        scalars[i, S_GOAL_DIST] = m[O_GOAL_DIST]
        scalars[i, S_LYAPUNOV] = out.energy[E_LYAPUNOV]
        scalars[i, S_ENERGY] = out.energy[E_STORAGE]
        scalars[i, S_TANK] = out.energy[E_TANK]
        scalars[i, S_SATURATED] = out.vector[V_SATURATED]


def _info_array(value: Any, n: int) -> np.ndarray:
    """An empty batch array for one info value, typed as Gymnasium's ``_add_info`` types it."""
    if type(value) in (int, float, bool) or isinstance(value, np.number):
        return np.zeros(n, dtype=type(value))
    if isinstance(value, np.ndarray):
        return np.zeros((n, *value.shape), dtype=value.dtype)
    return np.full(n, None, dtype=object)


def info_value(value: Any) -> Any:
    """A batch element as the single env's info holds it: Python scalars, array copies."""
    if isinstance(value, np.ndarray):
        return value.copy()
    return value.item() if isinstance(value, np.generic) else value


class CupboardVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """N copies of ``Cupboard-v0`` stepped in one compiled, multi-threaded call.

    ``num_envs`` copies, each built with ``**env_kwargs`` (any ``CupboardEnv`` keyword);
    ``max_episode_steps`` truncates as the registration's ``TimeLimit`` does;
    ``autoreset_mode`` is ``NEXT_STEP`` (default) or ``SAME_STEP`` (see the module
    docstring for both); ``num_threads`` threads step the copies, each a contiguous slice
    (default: one per core, at most one per copy; this thread is one of them).
    """

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        **env_kwargs: Any,
    ) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs!r} must be >= 1")
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode={mode.value!r}; valid: next_step, same_step")
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("the native vector env does not render; use render_mode=None")
        if max_episode_steps is not None and int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps={max_episode_steps!r} must be >= 1")
        if num_threads is not None and int(num_threads) < 1:
            raise ValueError(f"num_threads={num_threads!r} must be >= 1")
        self.num_envs = int(num_envs)
        self.envs = [CupboardEnv(**env_kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        if not first.controller.compiled:
            raise ValueError(
                "the native vector env needs a built-in assistance method, not the Python "
                f"method {first.controller.method.name!r}; use SyncVectorEnv"
            )
        if not first._loop_args:
            raise ValueError(
                "the native vector env needs guides with a compiled form (spline or GMR "
                f"library), not {type(first.guides).__name__}; use SyncVectorEnv"
            )
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.metadata = {**first.metadata, "autoreset_mode": mode}
        self.render_mode = None
        self.single_action_space = first.action_space
        self.single_observation_space = first.observation_space
        self.action_space = batch_space(first.action_space, self.num_envs)
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self._items = {t: [self._item(env, t) for env in self.envs] for t in first.tasks}
        self._batch = List([self._items[first.tasks[0]][i] for i in range(self.num_envs)])
        n, g = self.num_envs, len(first.guides)
        self._max_force = first.max_force
        self._frame_skip = first.frame_skip
        self._events = np.zeros(n, np.int64)
        self._collided = np.zeros(n, np.bool_)
        self._warnings = np.zeros(n, np.int64)
        self._obs = np.zeros((n, *first.observation_space.shape), np.float32)
        self._ee = np.zeros((n, 3))
        self._obj = np.zeros((n, 3))
        self._assist = np.zeros((n, 3))
        self._probs = np.zeros((n, g))
        self._weights = np.zeros((n, g))
        self._phases = np.zeros((n, g))
        self._scalars = np.zeros((n, N_SCALARS))
        self._last_obs = np.zeros_like(self._obs)
        self._prev_warnings = np.zeros(n, np.int64)
        self._to_go = np.zeros(n)
        self._n_collisions = np.zeros(n, np.int64)
        self._elapsed = np.zeros(n, np.int64)
        self._done = np.zeros(n, np.bool_)
        self._goal = np.zeros((n, 3))
        self._task = np.full(n, None, dtype=object)
        self._catcher = WarningCatcher()
        self._reset_once = False
        self._all = np.ones(n, np.bool_)
        # Contiguous slices of the copies, one per thread; this thread takes the first.
        self.num_threads = min(int(num_threads or os.cpu_count() or 1), n)
        edges = np.linspace(0, n, self.num_threads + 1).round().astype(int)
        self._slices = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]
        self._pool = ThreadPoolExecutor(self.num_threads - 1) if self.num_threads > 1 else None
        self._kernel = bound_entry_point(step_batch, (
            self._batch, 0, n, np.ones(n, np.uint8), np.zeros((n, 3)), self._frame_skip,
            self._events, self._collided, self._warnings, self._obs, self._ee, self._obj,
            self._assist, self._probs, self._weights, self._phases, self._scalars,
        ))  # fmt: skip

    @staticmethod
    def _item(env: CupboardEnv, task: str) -> BatchItem:
        """Copy ``env``'s bound kernel arguments for episodes of ``task`` (views, no copies)."""
        return BatchItem(tuple(env._loop_args), tuple(env._observe_args[task]))

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every copy; an int ``seed`` seeds copy i with ``seed + i`` (as SyncVectorEnv)."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        infos: dict[str, Any] = {}
        for i, s in enumerate(seeds):
            obs, info = self._reset_copy(i, s, options)
            self._obs[i] = obs
            self._add_info(infos, info, i)
        self._done[:] = False
        self._reset_once = True
        return self._obs.copy(), infos

    def _reset_copy(
        self, i: int, seed: int | None, options: dict[str, Any] | None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset copy i through its own env and take over its episode counters."""
        env = self.envs[i]
        obs, info = env.reset(seed=seed, options=options)
        self._batch[i] = self._items[info["task"]][i]
        self._last_obs[i] = obs
        self._prev_warnings[i] = env._warnings
        self._to_go[i] = env._to_go
        self._n_collisions[i] = 0
        self._elapsed[i] = 0
        self._goal[i] = info["goal_position"]
        self._task[i] = info["task"]
        return obs, info

    # ------------------------------------------------------------------ step
    def step(
        self, actions: NDArray[Any]
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Step every copy (or reset those that finished last step, in next-step mode)."""
        if not self._reset_once:
            raise gym.error.ResetNeeded("CupboardVectorEnv: call reset() before step()")
        act = np.asarray(actions, dtype=np.float64)
        if act.shape != (self.num_envs, 3):
            raise ValueError(f"actions must have shape ({self.num_envs}, 3), got {act.shape}")
        # Next-step autoreset: the copies that finished last step are reset, not stepped.
        # Rows of such copies are computed below like the others and then overwritten by
        # their reset (observation, info, reward 0, flags False).
        resetting = self._done.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        partial = resetting is not None and bool(resetting.any())
        stepping = ~resetting if partial else self._all
        finite = np.isfinite(act).all(axis=1)
        if not finite[stepping].all():
            bad = int(np.flatnonzero(~finite & stepping)[0])
            raise ValueError(f"action of env {bad} must be finite, got {act[bad].tolist()}")
        a = np.minimum(np.maximum(act, -1.0), 1.0)
        force = a * self._max_force
        effort = a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1] + a[:, 2] * a[:, 2]

        outputs = (
            stepping.view(np.uint8), force, self._frame_skip, self._events, self._collided,
            self._warnings, self._obs, self._ee, self._obj, self._assist, self._probs,
            self._weights, self._phases, self._scalars,
        )  # fmt: skip
        with self._catcher:
            slices = [
                self._pool.submit(self._kernel, self._batch, lo, hi, *outputs)
                for lo, hi in self._slices[1:]
            ]
            self._kernel(self._batch, *self._slices[0], *outputs)
            for done in slices:
                done.result()
        texts = self._catcher.take()
        s = self._scalars
        self._n_collisions += self._events
        error = self._warnings > self._prev_warnings
        if partial:
            error &= stepping  # a reset copy's counters are from before its reset
        self._prev_warnings[:] = self._warnings
        obs = self._obs.copy()
        warning_text = np.full(self.num_envs, "", dtype=object)
        errors = np.flatnonzero(error) if error.any() else ()
        for i in errors:
            warning_text[i] = texts if len(errors) == 1 and texts else self._counter_text(i)
            obs[i] = self._recover(i)
        if len(errors):
            self._last_obs[~error] = obs[~error]
        else:
            self._last_obs[:] = obs

        remaining = s[:, S_TO_GO] + s[:, S_TRACKING]
        progress = self._to_go - remaining
        if len(errors):
            progress[error] = 0.0
        self._to_go = remaining
        success = ~error & (s[:, S_SUCCESS] != 0.0)
        first = self.envs[0]
        r_progress = first.progress_weight * progress
        r_success = np.where(success, first.success_bonus, 0.0)
        r_collision = -first.collision_penalty * self._events - np.where(
            self._collided, first.contact_penalty, 0.0
        )
        r_effort = -first.effort_weight * effort
        rewards = 0.0 + r_progress + r_success + r_collision + r_effort
        terminated = success | error
        self._elapsed += 1
        truncated = (
            np.zeros(self.num_envs, np.bool_)
            if self.max_episode_steps is None
            else self._elapsed >= self.max_episode_steps
        )
        infos = {
            "ee_position": self._ee.copy(), "goal_position": self._goal.copy(),
            "task": self._task.copy(), "tracking_error": s[:, S_TRACKING].copy(),
            "collision": self._collided.copy(), "n_collisions": self._n_collisions.copy(),
            "guide_probabilities": self._probs.copy(), "guide_weights": self._weights.copy(),
            "guide_phases": self._phases.copy(),
            "operator_force": force,
            "assistance_force": self._assist.copy(), "success": success,
            "lyapunov": s[:, S_LYAPUNOV].copy(), "energy": s[:, S_ENERGY].copy(),
            "tank_energy": s[:, S_TANK].copy(), "physics_error": error,
            "physics_warning": warning_text, "object_position": self._obj.copy(),
            "distance_to_goal": s[:, S_GOAL_DIST].copy(),
            "torque_saturated": s[:, S_SATURATED] != 0.0,
            "reward_progress": r_progress, "reward_success": r_success,
            "reward_collision": r_collision, "reward_effort": r_effort,
        }  # fmt: skip
        for i in errors:
            self.envs[i]._physics_warning = warning_text[i]
            self._info_row(infos, self.envs[i]._info(bool(self._collided[i]), False, True), i)
        infos = self._with_masks(infos)
        if resetting is not None:
            for i in np.flatnonzero(resetting) if partial else ():
                obs[i], info = self._reset_copy(i, None, None)
                rewards[i], terminated[i], truncated[i] = 0.0, False, False
                self._info_row(infos, info, i)
            self._done = terminated | truncated
        else:
            done = terminated | truncated
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                final_info: dict[str, Any] = {}
                for i in np.flatnonzero(done):
                    final_obs[i] = obs[i].copy()
                    self._add_info(final_info, self._row(infos, i), i)
                    obs[i], info = self._reset_copy(i, None, None)
                    self._info_row(infos, info, i)
                final = {"final_obs": final_obs, "_final_obs": done.copy(),
                         "final_info": final_info, "_final_info": done.copy()}  # fmt: skip
                # Gymnasium's key order: the final entries come first when copy 0 is done.
                infos = {**final, **infos} if done[0] else {**infos, **final}
        return obs, rewards, terminated, truncated, infos

    def _recover(self, i: int) -> NDArray[np.float32]:
        """Copy i hit a physics error: restart it from home as ``CupboardEnv.step`` does.

        Returns the observation to report, the last good one.
        """
        env = self.envs[i]
        obs = self._last_obs[i].copy()
        env.scene.reset(qpos=env.scene.home_qpos)
        x0 = env.scene.wrist_position
        env.controller.reset(env.scene.home_qpos, env.controller.R_des, env._nearest_phases(x0))
        env._tick()
        self._prev_warnings[i] = env.scene.warning_count()
        self._last_obs[i] = env._observe()
        env._n_collisions = int(self._n_collisions[i])
        m = env._measures
        self._scalars[i, S_TRACKING], self._scalars[i, S_TO_GO] = m[O_TRACKING], m[O_TO_GO]
        return obs

    def _counter_text(self, i: int) -> str:
        """Copy i's warnings in MuJoCo's words, from its counters (see the module docstring)."""
        w = self.envs[i].scene.data.warning
        return counter_text(w.number, w.lastinfo)

    # ------------------------------------------------------------------ info helpers
    def _add_info(self, infos: dict[str, Any], info: dict[str, Any], i: int) -> None:
        """Put one copy's info dict into row i of the vector info (Gymnasium's layout)."""
        for key, value in info.items():
            if key not in infos:
                infos[key] = _info_array(value, self.num_envs)
                infos[f"_{key}"] = np.zeros(self.num_envs, np.bool_)
            infos[key][i] = value
            infos[f"_{key}"][i] = True

    @staticmethod
    def _info_row(infos: dict[str, Any], info: dict[str, Any], i: int) -> None:
        """Overwrite row i of existing info arrays with one copy's info dict."""
        for key, value in info.items():
            infos[key][i] = value

    @staticmethod
    def _row(infos: dict[str, Any], i: int) -> dict[str, Any]:
        """Copy i's info as the single env's dict (values as the env gives them)."""
        return {k: info_value(v[i]) for k, v in infos.items() if not k.startswith("_")}

    def _with_masks(self, infos: dict[str, Any]) -> dict[str, Any]:
        """Every key followed by its ``_key`` mask, all True: each copy reports every key."""
        out: dict[str, Any] = {}
        for key, value in infos.items():
            out[key] = value
            out[f"_{key}"] = self._all.copy()
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the threads and close every copy."""
        if self._pool is not None:
            self._pool.shutdown()
        for env in self.envs:
            env.close()
