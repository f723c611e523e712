"""Training the learned arbitration (``assistance_method="learned"``) with stable-baselines3.

The RL agent is the controller's arbitration, not an operator: its action is θ of
:mod:`pvf_gym.assist.learned` (how much each per-guide cue counts, and the stiffness scale),
chosen once per operator step, and the operator inside the env is a person of the person
model (:mod:`agents.person`). The env runs the method with ``drive="external"``: the action
is written into the method's state before each step and the observation is read from it
after (:func:`pvf_gym.assist.learned.set_input`, :func:`~pvf_gym.assist.learned.observation_of`),
so what the policy learns on is what it sees when it drives the shipped method.

**Held out.** People are drawn from their own root seed, :data:`PEOPLE_SEED`, which the
benchmark never uses (its population is ``SeedSequence([--seed, i])``, ``--seed`` 0 by
default), and the scenes are the family's seeds from :data:`TRAIN_SCENES`, disjoint from the
20 seeds the results evaluate on (0-19). Each episode draws a new person (reliance, arm
stiffness and the rest from the shipped population's ranges, :func:`agents.person.default_ranges`),
a probability of a change of mind from its whole valid range, a scene and a task.

**Reward** (per operator step of Δt), in the units the benchmark reports, fixed before any
evaluation (never tuned to the benchmark):

    r = −Δt (e / 1 cm + ‖F_h‖ / 20 N) + B · [placed],

with e the tracking error to the intended guide (``info["tracking_error"]``), F_h the
person's force (the effort measure's integrand, ``info["operator_force"]``) and B =
:data:`SUCCESS_BONUS` = 10: a success is worth 10 s of 1 cm error or of a 20 N push, about
what a whole reach costs in both (episodes last 3-5 s at 1-2 cm and 10-20 N), so neither
cost can buy success away and neither dominates the other. 20 N is the benchmark's
straight-push cap, 1 cm its unit of error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.person import RANGES, Person, default_ranges, person_of_seed
from pvf_gym.assist import learned
from pvf_gym.benchmark.operator import bind_operator

PEOPLE_SEED = 2929
"""Root seed of the training people; the benchmark's are ``SeedSequence([0, i])``."""
TRAIN_SCENES = tuple(range(100, 116))
"""The family's scene seeds trained on; the results evaluate on 0-19."""
SUCCESS_BONUS = 10.0
ERROR_UNIT = 0.01
FORCE_UNIT = 20.0
ENV_ID = "pvf_gym/Shelves-v0"


def step_reward(tracking_error: float, operator_force: NDArray[np.float64], dt: float, placed: bool) -> float:
    """r = −Δt (e / 1 cm + ‖F_h‖ / 20 N) + B [placed] (module docstring)."""
    cost = tracking_error / ERROR_UNIT + float(np.linalg.norm(operator_force)) / FORCE_UNIT
    return -dt * cost + (SUCCESS_BONUS if placed else 0.0)


def training_person(index: int, people_seed: int = PEOPLE_SEED) -> Person:
    """Training person ``index``: drawn like the benchmark's people from the shipped ranges,
    from ``SeedSequence([people_seed, index])``, with a change of mind drawn over its whole
    range from the same stream."""
    seq = np.random.SeedSequence([people_seed, index])
    person = person_of_seed(seq, default_ranges(), f"train{index}")
    lo, hi = RANGES["change_of_mind"]
    mind = float(np.random.default_rng(seq.spawn(1)[0]).uniform(lo, hi))
    return Person(replace(person.params, change_of_mind=mind), habit=person.habit, name=person.name)


class ArbitrationEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """The arbitration's MDP: observation and action of :mod:`pvf_gym.assist.learned`.

    One env copy of ``pvf_gym/Shelves-v0`` per scene seed is built on first use and kept;
    every reset draws a scene, a person (:func:`training_person`, numbered by this copy's
    ``rank`` and episode count, so copies never share a person) and lets the env draw the
    task. Episodes run in "multi"; they end as the scene's episodes do.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        scene_seeds: Sequence[int] = TRAIN_SCENES,
        n_goals: int = 3,
        people_seed: int = PEOPLE_SEED,
        rank: int = 0,
    ) -> None:
        if not scene_seeds:
            raise ValueError("scene_seeds is empty; give at least one training scene seed")
        self.scene_seeds = tuple(int(s) for s in scene_seeds)
        self.n_goals = int(n_goals)
        self.people_seed = int(people_seed)
        self.rank = int(rank)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (learned.N_OBS,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (learned.N_ACTION,), np.float32)
        self._envs: dict[int, gym.Env[Any, Any]] = {}
        self._episodes = 0
        self._env: gym.Env[Any, Any] | None = None
        self._person: Person | None = None
        self._obs: Any = None
        self._info: dict[str, Any] = {}
        self.last_episode: dict[str, float] = {}
        self._sums = np.zeros(3)

    def _scene(self, seed: int) -> gym.Env[Any, Any]:
        if seed not in self._envs:
            self._envs[seed] = gym.make(
                ENV_ID, scene_seed=seed, n_goals=self.n_goals, assistance="multi",
                assistance_method="learned", assistance_params={"drive": "external"},
            )  # fmt: skip
        return self._envs[seed]

    def _method_state(self) -> NDArray[np.float64]:
        assert self._env is not None
        return self._env.unwrapped.controller.state.method_state

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Draw a scene, a person and a seed; the observation is the reset tick's."""
        super().reset(seed=seed)
        scene = self.scene_seeds[int(self.np_random.integers(len(self.scene_seeds)))]
        self._env = self._scene(scene)
        index = self._episodes * 1000 + self.rank
        self._episodes += 1
        self._person = training_person(index, self.people_seed)
        bind_operator(self._person, self._env)
        episode_seed = int(self.np_random.integers(2**31))
        self._obs, self._info = self._env.reset(seed=episode_seed)
        self._person.reset(seed=episode_seed)
        self._sums[:] = 0.0
        return learned.observation_of(self._method_state()).astype(np.float32), {"scene_seed": scene}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """θ for one operator step; the person acts, the env steps. At the end, ``info``
        holds the episode's ``episode_measures`` (success, time, error, effort)."""
        assert self._env is not None and self._person is not None
        learned.set_input(self._method_state(), np.asarray(action, dtype=np.float64))
        force = self._person(self._obs, self._info)
        self._obs, _, terminated, truncated, info = self._env.step(force)
        self._info = info
        dt = float(self._env.unwrapped.dt)
        placed = bool(info["success"])
        reward = step_reward(float(info["tracking_error"]), info["operator_force"], dt, placed)
        self._sums += (dt, dt * float(info["tracking_error"]),
                       dt * float(np.linalg.norm(info["operator_force"])))  # fmt: skip
        out: dict[str, Any] = {}
        if terminated or truncated:
            t, err, effort = self._sums
            out["episode_measures"] = {"success": float(placed), "time_s": t,
                                       "error_cm": 100.0 * err / max(t, 1e-9), "effort_Ns": effort}  # fmt: skip
        obs = learned.observation_of(self._method_state()).astype(np.float32)
        return obs, reward, bool(terminated), bool(truncated), out

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()
