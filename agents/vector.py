"""An SB3 ``VecEnv`` over the native batched vector env, for ``pvf train --vec-env native``.

:class:`~pvf_gym.envs.vector.CupboardVectorEnv` steps all copies in one compiled,
multi-threaded call in this process; SB3's ``SubprocVecEnv`` instead pays a pipe round trip
per copy and step and one process per copy. SB3 expects what Gymnasium calls same-step
autoreset: a finished copy is reset within the step, its last observation goes into
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` says whether the time
limit ended it; so the vector env runs in ``AutoresetMode.SAME_STEP``.

Only finished copies get their full info dict (with ``is_success``, the key SB3's
``VecMonitor`` and callbacks read); the others get ``{}``: SB3's algorithms read infos
only at episode ends, and building N dicts per step would cost more than the physics
saves.

A ``--modes`` run (``modes`` given) does per copy what :class:`~agents.limits.HumanLimits`
does per env: a :class:`~agents.limits.ModeDraw` draws each episode's mode, handed to the
copy as its ``assistance`` reset option, and a :class:`~agents.limits.LimitState` delays the
observations and limits the force. The vector env then runs with autoreset disabled, and
the adapter resets finished copies itself (Gymnasium's ``reset_mask``) with their newly
drawn modes. Observations, rewards and dones equal ``DummyVecEnv`` of ``HumanLimits``-wrapped
envs (``tests/test_native_training.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from agents.limits import Limits, LimitState, ModeDraw
from pvf_gym.envs.vector import CupboardVectorEnv, info_value


class NativeVecEnv(VecEnv):
    """``num_envs`` copies of ``Cupboard-v0`` (``**env_kwargs``) as one SB3 ``VecEnv``.

    With ``modes`` each copy draws its mode per episode and acts under ``limits`` (the
    module docstring); without, the copies run the env's own mode, unlimited.
    """

    def __init__(
        self,
        num_envs: int,
        env_kwargs: dict[str, Any],
        max_episode_steps: int | None,
        modes: list[str] | None = None,
        limits: Limits | None = None,
        mode_weights: list[float] | None = None,
    ) -> None:
        self.limited = bool(modes)
        mode = AutoresetMode.DISABLED if self.limited else AutoresetMode.SAME_STEP
        self.venv = CupboardVectorEnv(
            num_envs=num_envs, max_episode_steps=max_episode_steps, autoreset_mode=mode,
            **env_kwargs,
        )  # fmt: skip
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._actions = np.zeros((num_envs, 3), np.float32)
        first = self.venv.envs[0]
        self.draws = [ModeDraw(modes, mode_weights) for _ in range(num_envs)] if modes else []
        self.states = (
            [LimitState(limits or Limits(), first.dt, first.max_force) for _ in range(num_envs)]
            if modes
            else []
        )
        self.modes = [first.assistance] * num_envs

    def reset(self) -> np.ndarray:
        """Reset every copy with the seeds given to ``seed()`` (then forgotten, as in SB3)."""
        seeds = [s if s is None else int(s) for s in self._seeds]
        options = dict(self._options[0]) if self._options and self._options[0] else {}
        if self.limited:
            self.modes = [draw.draw(seed) for draw, seed in zip(self.draws, seeds, strict=True)]
            options = {"assistance": list(self.modes), **options}
        obs, _ = self.venv.reset(seed=seeds, options=options or None)
        if self.limited:
            obs = np.stack([state.reset(o) for state, o in zip(self.states, obs, strict=True)])
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions; the batch is stepped in :meth:`step_wait` (nothing runs aside)."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One batched step; finished copies come back already reset."""
        if self.limited:
            return self._step_limited()
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = _final_row(info["final_info"], i, info["final_obs"][i], terminated, truncated)
        return obs, rewards.astype(np.float32), dones, infos

    def _step_limited(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """A step of a ``--modes`` run: limited forces in, delayed observations out."""
        applied = np.stack(
            [state.limit(a) for state, a in zip(self.states, self._actions, strict=True)]
        )
        obs, rewards, terminated, truncated, info = self.venv.step(applied)
        dones = terminated | truncated
        seen = np.stack([state.observe(o) for state, o in zip(self.states, obs, strict=True)])
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = _final_row(info, i, seen[i].copy(), terminated, truncated)
            infos[i]["assistance"] = self.modes[i]
        if dones.any():
            for i in np.flatnonzero(dones):
                self.modes[i] = self.draws[i].draw()
            fresh, _ = self.venv.reset(
                options={"reset_mask": dones, "assistance": list(self.modes)}
            )
            for i in np.flatnonzero(dones):
                seen[i] = self.states[i].reset(fresh[i])
        return seen, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Stop the vector env's threads and close its copies."""
        self.venv.close()

    def _copies(self, indices: VecEnvIndices) -> list[Any]:
        """The copies SB3's ``indices`` name (all by default)."""
        return [self.venv.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of each copy (a ``CupboardEnv``, unwrapped)."""
        return [getattr(env, attr_name) for env in self._copies(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute on each copy."""
        for env in self._copies(indices):
            setattr(env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Call a method of each copy."""
        return [getattr(env, method_name)(*method_args, **kwargs) for env in self._copies(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No copy is wrapped: the batch steps the bare envs."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No images: the batch is built without renderers."""
        return [None] * self.num_envs


def _final_row(
    info: dict[str, Any], i: int, last_obs: np.ndarray, terminated: np.ndarray,
    truncated: np.ndarray,
) -> dict[str, Any]:
    """Copy i's info at its episode's end, with the keys SB3 reads there."""
    row = {k: info_value(v[i]) for k, v in info.items() if not k.startswith("_")}
    row["is_success"] = bool(row["success"])
    row["terminal_observation"] = last_obs
    row["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
    return row

