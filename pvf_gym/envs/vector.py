"""The native batched vector env: N copies of ``Cupboard-v0`` stepped in one compiled call.

``gym.make_vec("pvf_gym/Cupboard-v0", num_envs=N)`` (the default ``vectorization_mode``,
``"vector_entry_point"``) builds a :class:`CupboardVectorEnv`. Each copy is a full
:class:`~pvf_gym.envs.cupboard.CupboardEnv` with its own ``MjData`` and controller, used as it
is for construction, ``reset`` and rendering. A step goes through the same step core as the
single env (:mod:`pvf_gym.envs.core`), over all copies at once: one compiled call, with the
GIL released and the copies spread over threads, runs each copy's physics steps, controller,
observation, rewards and success test. So observations, rewards and info are bit for bit
those of N single envs stepped alone (``tests/test_vector.py`` holds them equal to
``SyncVectorEnv``, physics errors, per-copy modes and user guide sets included).

**Autoreset**, as Gymnasium 1.x's vector envs (``metadata["autoreset_mode"]``):

* ``NEXT_STEP`` (default, as ``SyncVectorEnv``): the step on which copy i terminates or
  truncates returns its last observation and info as they are; the next ``step`` call
  resets copy i instead of stepping it (its action is ignored) and returns the reset
  observation and info, reward 0, ``terminated`` and ``truncated`` False;
* ``SAME_STEP``: a finished copy is reset within the same step, its last observation and
  info under ``final_obs`` and ``final_info`` (the SB3 adapter :mod:`agents.vector` uses it);
* ``DISABLED``: nothing resets by itself; reset finished copies with
  ``reset(options={"reset_mask": mask})`` (Gymnasium's partial reset). Until then a
  finished copy is held: it is not stepped (no physics is spent on it, its action is not
  read), its observation and info stay those of its last step, its reward is 0 and its
  ``terminated``/``truncated`` stay as they ended. The benchmark's batched runner relies on
  it to refill copies as their episodes end.

Truncation comes after ``max_episode_steps`` steps (500 from the registration), as the
single env's ``TimeLimit`` does.

**Reset options per copy.** ``reset(options=...)`` takes the single env's options. A value
of ``assistance`` or ``task`` may be one per copy (a list or tuple of ``num_envs`` entries);
``wrist_position`` (num_envs, 3) and ``qvel`` (num_envs, nv) likewise; a single value applies
to every copy. ``reset_mask`` (bool, (num_envs,)) resets only those copies; the others keep
their state, and the info holds only the reset copies' rows (their ``_key`` masks True).

``info`` is Gymnasium's vector format: every key of the single env's ``info`` as an array
over the copies, with its ``_key`` mask. MuJoCo's warning texts (``physics_warning``) are
caught for the whole batch; when more than one copy hits a physics error in the same step,
each gets the text of its own warning counters.

**Rendering**: ``render_mode="rgb_array"`` gives each copy its renderer; ``render()``
returns one frame per copy, a tuple, as ``SyncVectorEnv`` does. ``"human"`` (one window per
copy) is refused.

**Threads**: the copies step in contiguous slices, one per thread, the calling thread one
of them. By default (``num_threads=None``) the step core times one thread against one per
core on the batch's own steps and keeps the faster (:mod:`pvf_gym.envs.threads`): on a
2-core machine whose other core is busy, a second thread costs more than it saves. Pass
``num_threads`` to fix it; results are the same on any number of threads.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from pvf_gym.envs.core import R_TOTAL, StepCore
from pvf_gym.envs.cupboard import CupboardEnv

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)
PER_COPY_NAMES = ("assistance", "task")
PER_COPY_VECTORS = ("wrist_position", "qvel")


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
    """N copies of ``Cupboard-v0`` stepped through one step core (see the module docstring).

    ``num_envs`` copies, each built with ``**env_kwargs`` (any ``CupboardEnv`` keyword,
    ``render_mode`` included); ``max_episode_steps`` truncates as the registration's
    ``TimeLimit`` does; ``autoreset_mode`` is ``NEXT_STEP`` (default), ``SAME_STEP`` or
    ``DISABLED``; ``num_threads`` threads step the copies (None: chosen by timing, see the
    module docstring).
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
        if mode not in AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode={mode.value!r}; valid: {[m.value for m in AUTORESET_MODES]}"
            )
        render_mode = env_kwargs.get("render_mode")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode={render_mode!r}: the vector env renders 'rgb_array' (one frame "
                "per copy) or None; for a window, use a single env"
            )
        if max_episode_steps is not None and int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps={max_episode_steps!r} must be >= 1")
        if num_threads is not None and int(num_threads) < 1:
            raise ValueError(f"num_threads={num_threads!r} must be >= 1")
        self.num_envs = int(num_envs)
        self.envs = [CupboardEnv(**env_kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.metadata = {**first.metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.single_action_space = first.action_space
        self.single_observation_space = first.observation_space
        self.action_space = batch_space(first.action_space, self.num_envs)
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self._core = StepCore(
            self.envs, first.tasks, len(first.guides), first.core.weights, num_threads
        )
        n = self.num_envs
        self._elapsed = np.zeros(n, np.int64)
        self._done = np.zeros(n, np.bool_)
        self._reset_once = False
        self._all = np.ones(n, np.bool_)
        self._none = np.zeros(n, np.bool_)
        self._frame_skip = first.frame_skip

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset the copies (all, or those of ``options["reset_mask"]``).

        An int ``seed`` seeds copy i with ``seed + i`` (as ``SyncVectorEnv``); options are
        the single env's, each one value for all copies or one per copy (module docstring).
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"{len(seeds)} seeds for {n} envs")
        opts = dict(options or {})
        mask = self._reset_mask(opts.pop("reset_mask", None))
        rows = np.flatnonzero(mask) if mask is not None else range(n)
        per_copy = [self._copy_options(opts, int(i)) for i in rows]
        infos: dict[str, Any] = {}
        for i, copy_options in zip(rows, per_copy, strict=True):
            self._reset_copy(int(i), seeds[int(i)], copy_options)
            self._add_info(infos, self._core.info(int(i)), int(i))
        if mask is None:
            self._done[:] = False
            self._reset_once = True
        else:
            self._done[mask] = False
        return self._core.obs.copy(), infos

    def _reset_mask(self, mask: Any) -> NDArray[np.bool_] | None:
        """Gymnasium's ``reset_mask`` option checked: a bool array with one entry per copy."""
        if mask is None:
            return None
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (
            self.num_envs,
        ):
            raise ValueError(
                f"reset_mask must be a numpy bool array of shape ({self.num_envs},), "
                f"got {mask!r}"
            )
        if not mask.any():
            raise ValueError("reset_mask must select at least one copy")
        if not self._reset_once:
            raise ValueError("reset_mask needs a first reset of every copy; call reset() first")
        return mask

    def _copy_options(self, options: dict[str, Any], i: int) -> dict[str, Any] | None:
        """Copy i's share of the reset options (module docstring, "Reset options per copy")."""
        if not options:
            return None
        out: dict[str, Any] = {}
        for key, value in options.items():
            if key in PER_COPY_NAMES and isinstance(value, (list, tuple, np.ndarray)):
                if len(value) != self.num_envs:
                    raise ValueError(
                        f"reset option {key!r} has {len(value)} entries for {self.num_envs} "
                        "copies; give one value or one per copy"
                    )
                value = value[i]
            elif key in PER_COPY_VECTORS and np.ndim(value) == 2:
                rows = np.asarray(value)
                if rows.shape[0] != self.num_envs:
                    raise ValueError(
                        f"reset option {key!r} has {rows.shape[0]} rows for {self.num_envs} "
                        "copies; give one vector or one row per copy"
                    )
                value = rows[i]
            out[key] = value
        return out

    def _reset_copy(self, i: int, seed: int | None, options: dict[str, Any] | None) -> None:
        """Reset copy i through its own env and start its episode in the step core."""
        self.envs[i].reset(seed=seed, options=options)
        self._core.begin(i)
        self._elapsed[i] = 0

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
        # The copies that finished at an earlier step are not stepped: next-step autoreset
        # resets them now; with autoreset disabled they are held until reset_mask resets them.
        # The common path (every copy steps) costs as few numpy calls as it can.
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
        partial = not same_step and bool(self._done.any())
        waiting = self._done.copy() if partial else self._none
        stepping = ~waiting if partial else self._all
        if not (np.isfinite(act[stepping]) if partial else np.isfinite(act)).all():
            bad = int(np.flatnonzero(~np.isfinite(act).all(axis=1) & stepping)[0])
            raise ValueError(f"action of env {bad} must be finite, got {act[bad].tolist()}")
        core = self._core
        core.actions[:] = act
        core.step(self._frame_skip, stepping if partial else None)
        if partial:
            self._elapsed[stepping] += 1
        else:
            self._elapsed += 1
        holding = partial and self.autoreset_mode == AutoresetMode.DISABLED
        if partial and not holding:
            for i in np.flatnonzero(waiting):
                self._reset_copy(int(i), None, None)
        obs = core.obs.copy()
        rewards = core.rewards[:, R_TOTAL].copy()
        if holding:
            rewards[waiting] = 0.0
        terminated = core.terminated()
        truncated = (
            np.zeros(self.num_envs, np.bool_)
            if self.max_episode_steps is None
            else self._elapsed >= self.max_episode_steps
        )
        # The masks of a step are one read-only array (a mask is never written by its
        # reader, and twenty copies per step cost more than the rest of the step's Python).
        mask = self._all.copy()
        mask.flags.writeable = False
        infos: dict[str, Any] = core.info_with_masks(mask)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                final_info: dict[str, Any] = {}
                for i in np.flatnonzero(done):
                    final_obs[i] = obs[i].copy()
                    self._add_info(final_info, self._row(infos, i), i)
                    self._reset_copy(int(i), None, None)
                    obs[i] = core.obs[i]
                    self._info_row(infos, core.info(int(i)), i)
                final = {"final_obs": final_obs, "_final_obs": done.copy(),
                         "final_info": final_info, "_final_info": done.copy()}  # fmt: skip
                # Gymnasium's key order: the final entries come first when copy 0 is done.
                infos = {**final, **infos} if done[0] else {**infos, **final}
        else:
            self._done = terminated | truncated
        return obs, rewards, terminated, truncated, infos

    # ------------------------------------------------------------------ rendering
    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One ``rgb_array`` frame per copy (as ``SyncVectorEnv``), or None without a mode."""
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)  # type: ignore[misc]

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

    @property
    def num_threads(self) -> int:
        """The thread count the step core uses now (chosen by timing unless fixed)."""
        return self._core.threads.next()

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the threads and close every copy."""
        self._core.close()
        for env in self.envs:
            env.close()
