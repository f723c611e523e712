"""A human body between a policy and the wrist: the policy plans, the person's arm pushes.

A learned operator should be limited as a person is, not by rules bolted onto a force
command. So the policy commands what the nervous system commands, a planned hand point,
and the arm of :mod:`agents.person` turns it into the force on the wrist
(:func:`agents.person.arm_force`, the one function of that law: impedance K_h, D_h about
the plan on the current state, signal-dependent noise, saturation at the comfort force,
co-contraction against a pull away from the person's way, saturation at the strength).
Everything voluntary sees the world one reaction delay late, as the people do: the policy
observes the env's observation ``delay`` seconds old (the first one until then).

* :class:`Body` is that arm and its delay for one episode, the one step code used in
  training (:class:`HumanBody`, a Gymnasium wrapper) and in acting
  (:class:`agents.trained.BodyOperator`, what ``agents:load?name=ppo`` returns), so that
  the benchmarked operator is exactly the body it was trained in.
* :class:`HumanBody` also draws the episode's assistance mode (``modes``, as
  :class:`agents.limits.HumanLimits` does) and replaces the env's reward by the human
  cost of :mod:`agents.human_cost`, which never reads the guides.

The action, in [-1, 1]³, is where the planned point's offset from the wrist as seen is
going, in units of ``reach`` m: the offset δ moves toward reach · a with the time constant
of a voluntary adaptation (0.1 s, :func:`agents.person.yield_step`, the step by which a
person's plan gives way to a guide), and x_plan = x_seen + δ. The policy thus commands the
plan's motion, not jumps of it: a command that changes every 20 ms (an RL policy's
exploration) does not become a force that does, whose jerk no arm produces. The plan is
a point at rest (ẋ_plan = 0):
the arm's damping D_h then resists the wrist's motion, as a person's does when holding a
point, and the policy moves the wrist by moving the point ahead of it. ``reach`` is 0.1
m: at the fastest arm (K_h = 1000 N/m) a full command asks for 100 N, beyond every
person's comfort force (10-40 N), so the policy can use the whole force the arm gives.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.human_cost import HumanCost, HumanReward
from agents.limits import ModeDraw
from agents.person import PersonParams, agreement_with, arm_force, check_param, yield_step
from agents.scene_map import SceneMap
from pvf_gym.benchmark.operator import BoundOperator, EnvFacts
from pvf_gym.conventions import OBS_FORCE, OBS_VELOCITY, OBS_WRIST

FloatArray = NDArray[np.float64]

REACH = 0.1
"""Offset of the planned point from the wrist at action 1, m (see the module docstring)."""
NOISE_STREAM = 0x626F6479
"""Key of the body's motor-noise stream beside an episode's seed ("body")."""


def body_params(**person_params: Any) -> PersonParams:
    """A person's parameters by name (:class:`agents.person.PersonParams`), the rest default.

    An unknown name or a value out of its range is a ``ValueError`` naming it and the
    valid names or range (:func:`agents.person.check_param`).
    """
    for name, value in person_params.items():
        check_param(name, value)
    return replace(PersonParams(), **{k: float(v) for k, v in person_params.items()})


def delay_steps(delay: float, dt: float) -> int:
    """The reaction delay in env steps of ``dt`` s, as :class:`agents.person.Person` rounds it."""
    return int(round(delay / dt))


class Body:
    """One episode of a person's arm and reaction delay (see the module docstring).

    Call :meth:`start` with the episode's first observation, then per step
    :meth:`force` (the action for the observation last pushed) and :meth:`observe` (the
    next observation). Forces are in newtons; :meth:`env_action` puts them in the env's
    action units.
    """

    def __init__(
        self, params: PersonParams, dt: float, max_force: float, reach: float = REACH
    ) -> None:
        if not (math.isfinite(reach) and reach > 0):
            raise ValueError(f"reach={reach!r} must be a positive number of metres")
        self.params = params
        self.dt = float(dt)
        self.max_force = float(max_force)
        self.reach = float(reach)
        self.delay_steps = delay_steps(params.delay, self.dt)
        self._ring: deque[NDArray[np.float32]] = deque(maxlen=self.delay_steps + 1)
        self._now: NDArray[np.float32] | None = None
        self._rng = np.random.default_rng()
        self.planned_point = np.zeros(3)
        self.offset = np.zeros(3)

    def start(self, obs: NDArray[np.float32], seed: int | None) -> NDArray[np.float32]:
        """A new episode: the ring holds ``obs`` only; ``seed`` fixes the motor noise.

        ``None`` continues the noise stream of the last episode (SB3 resets without a
        seed after the first); returns what the policy sees now (``obs``).
        """
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), NOISE_STREAM])
        first = np.array(obs, dtype=np.float32)
        self._ring.clear()
        self._ring.extend([first] * (self.delay_steps + 1))
        self._now = first
        self.offset = np.zeros(3)
        return first.copy()

    def observe(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Push the env's newest observation; the one ``delay_steps`` old (what is seen)."""
        self._now = np.array(obs, dtype=np.float32)
        self._ring.append(self._now)
        return self._ring[0].copy()

    @property
    def seen(self) -> NDArray[np.float32]:
        """The observation the policy acts on now (``delay_steps`` old)."""
        return self._ring[0]

    def force(self, action: NDArray[Any]) -> FloatArray:
        """The arm's force on the wrist for the planned-point command ``action``, N (3,).

        The commanded offset is approached with the time constant of a voluntary
        adaptation (:func:`agents.person.yield_step`, as a person's plan gives way); the
        plan is made on the seen observation (the wrist a delay ago, the felt assistance
        force then); the impedance acts on the current wrist state.
        """
        if self._now is None:
            raise RuntimeError("Body.start(obs, seed) must be called before the first force")
        a = np.asarray(action, dtype=np.float64).reshape(3)
        if not np.isfinite(a).all():
            raise ValueError(f"the body's command must be finite, got {a.tolist()}")
        seen = self.seen.astype(np.float64)
        now = self._now.astype(np.float64)
        x_seen = seen[OBS_WRIST]
        self.offset = yield_step(self.offset, self.reach * np.clip(a, -1.0, 1.0), self.dt)
        self.planned_point = x_seen + self.offset
        felt = seen[OBS_FORCE] * self.max_force
        agreement = agreement_with(felt, self.planned_point - x_seen)
        return arm_force(
            self.params, self.planned_point, np.zeros(3), now[OBS_WRIST], now[OBS_VELOCITY],
            felt, agreement, self._rng.standard_normal(3),
        )  # fmt: skip

    def env_action(self, force: FloatArray) -> NDArray[np.float32]:
        """``force`` (N) in the env's action units, clipped to its box."""
        return np.clip(force / self.max_force, -1.0, 1.0).astype(np.float32)


class HumanBody(gym.Wrapper[Any, Any, Any, Any]):
    """Gymnasium wrapper: the policy commands a planned hand point, a person's arm pushes.

    ``HumanBody(env, **person_params)``: the person's parameters by name (those of
    :class:`agents.person.PersonParams`; the rest take its defaults). Keywords beside them:

    * ``modes``, ``mode_weights``: the assistance modes drawn per episode
      (:class:`agents.limits.ModeDraw`; default all three);
    * ``cost``: the :class:`agents.human_cost.HumanCost` weights of the reward (default
      its defaults); the reward is always the human cost, never the env's guide-based
      one, and its terms are in ``info["human_cost"]``;
    * ``reach``: m per unit command (:data:`REACH`).

    The observation is the env's, one reaction delay late; the action space is
    ``Box(-1, 1, (3,))``: the planned point's offset from the seen wrist in ``reach`` units.
    ``info["arm_force"]`` is the arm's force (N); the env's ``info["assistance"]`` is the mode.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        *,
        modes: list[str] | tuple[str, ...] | None = None,
        mode_weights: list[float] | tuple[float, ...] | None = None,
        cost: HumanCost | None = None,
        reach: float = REACH,
        **person_params: float,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        self.params = body_params(**person_params)
        self.body = Body(self.params, float(base.dt), float(base.max_force), reach)
        self.draws = ModeDraw(modes, mode_weights)
        self.modes = self.draws.modes
        self.cost = cost or HumanCost.defaults(self.params)
        self.scene_map = SceneMap.from_scene(base.scene)
        self.reward_of = HumanReward(self.cost, self.scene_map, float(base.dt))
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.mode = str(base.assistance)

    @property
    def person_params(self) -> dict[str, float]:
        """The body's person parameters by name."""
        return asdict(self.params)

    def reset(
        self, *, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Draw the mode, reset the env, start the body and the cost on the first state."""
        obs, info, self.mode = self.draws.reset(self.env, seed, options)
        self.reward_of.start(obs, info)
        return self.body.start(obs, seed), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """The arm's force for the command; the delayed observation and the human cost."""
        force = self.body.force(action)
        obs, _, terminated, truncated, info = self.env.step(self.body.env_action(force))
        applied = np.asarray(info.get("operator_force", force), dtype=np.float64)
        terms = self.reward_of.step(obs, info, applied)
        info.update(arm_force=force, human_cost=terms)
        return self.body.observe(obs), float(sum(terms.values())), terminated, truncated, info


class BodyPolicy(Protocol):
    """What a :class:`BodyOperator` drives: a deterministic ``predict`` of the plan command."""

    name: str
    metadata: dict[str, Any]

    def predict(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """The planned-point command for one (delayed) observation, in [-1, 1]³."""
        ...


def scene_file(scene: Any) -> str:
    """The file name of a scene (its identity in a trained operator's ``scenes`` record)."""
    return Path(str(getattr(scene, "xml_path", ""))).name


class BodyOperator(BoundOperator):
    """A policy trained in a :class:`HumanBody`, acting through the same :class:`Body`.

    ``pvf benchmark`` hands operators the env's raw observations: this operator delays
    them, asks the policy for its plan and returns the arm's force, so the benchmark
    measures the body the policy was trained in. ``scenes`` are the scene files it was
    trained on: binding it to another scene is a ``ValueError`` naming both (one line in
    ``pvf benchmark``), never a silent run.

    The policy was trained with the training env's ``max_force`` (``train_max_force``): the
    felt force it sees is put in those units; the arm's force is in newtons and becomes the
    driven env's action.
    """

    def __init__(
        self,
        policy: BodyPolicy,
        params: PersonParams,
        reach: float,
        scenes: list[str],
        train_max_force: float,
    ) -> None:
        self.policy = policy
        self.name = policy.name
        self.metadata = policy.metadata
        self.params = params
        self.reach = float(reach)
        self.scenes = list(scenes)
        self.train_max_force = float(train_max_force)
        self._body: Body | None = None
        self._fresh = True
        self._seed: int | None = None
        self._dt = 0.0
        self._max_force = 0.0
        self._rows: list[Body] = []
        self._row_fresh: list[bool] = []
        self._row_seeds: list[int | None] = []

    def on_bind(self, facts: EnvFacts) -> None:
        """A body at the env's ``dt`` and ``max_force``; refuse a scene it was not trained on."""
        name = scene_file(facts.scene)
        if self.scenes and name not in self.scenes:
            raise ValueError(
                f"trained operator {self.name!r} was trained on the scenes {self.scenes}, not on "
                f"{name!r} (an untrained scene): train it there (pvf train --env-ids) or leave "
                "it out of --operators"
            )
        self._dt, self._max_force = facts.dt, facts.max_force
        self._body = Body(self.params, facts.dt, facts.max_force, self.reach)
        self._fresh = True
        self._rows = []

    def reset(self, seed: int | None = None) -> None:
        """A new episode: the next observation is its first; ``seed`` fixes the motor noise."""
        self._fresh = True
        self._seed = seed

    def _scaled(self, seen: NDArray[np.float32]) -> NDArray[np.float32]:
        """What the policy sees: the felt force in its training env's units."""
        scaled = np.array(seen, dtype=np.float32)
        scaled[..., OBS_FORCE] *= np.float32(self._max_force / self.train_max_force)
        return scaled

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The arm's force (env units) for the policy's plan on the delayed observation."""
        body = self._body
        if body is None:
            raise RuntimeError(f"{self.name}: call bind(env) before the first step")
        if self._fresh:
            seen = body.start(obs, self._seed)
            self._fresh = False
        else:
            seen = body.observe(obs)
        return body.env_action(body.force(self.policy.predict(self._scaled(seen))))

    def reset_batch(self, seeds: Sequence[int | None], mask: NDArray[np.bool_]) -> None:
        """Rows of ``mask`` start new episodes with ``seeds`` (a full mask sets the row count)."""
        rows = np.asarray(mask, dtype=np.bool_)
        if rows.ndim != 1 or len(seeds) != len(rows):
            raise ValueError(f"reset_batch needs one seed per row, got {len(seeds)} for {rows.shape}")
        if self._body is None:
            raise RuntimeError(f"{self.name}: call bind(env) before the first step")
        if rows.all() and len(rows) != len(self._rows):
            self._rows = [Body(self.params, self._dt, self._max_force, self.reach) for _ in rows]
            self._row_fresh = [True] * len(rows)
            self._row_seeds = [None] * len(rows)
        if len(rows) != len(self._rows):
            raise ValueError(f"{self.name}: a mask of {len(rows)} rows for {len(self._rows)}")
        for k in np.flatnonzero(rows).tolist():
            self._row_fresh[k], self._row_seeds[k] = True, seeds[k]

    def act_batch(self, obs: NDArray[np.float32], infos: dict[str, Any]) -> NDArray[np.float32]:
        """The (n, 3) forces of n rows: each row its own :class:`Body`, as ``__call__`` alone.

        One policy call for every row (``predict_batch`` when the policy has it, which gives
        row k what ``predict`` gives it), so row k acts as the same episode alone.
        """
        rows = np.asarray(obs)
        if len(rows) != len(self._rows):
            raise ValueError(f"{self.name}: {len(rows)} observations for {len(self._rows)} rows")
        seen = []
        for k, body in enumerate(self._rows):
            if self._row_fresh[k]:
                seen.append(body.start(rows[k], self._row_seeds[k]))
                self._row_fresh[k] = False
            else:
                seen.append(body.observe(rows[k]))
        scaled = self._scaled(np.stack(seen))
        batch = getattr(self.policy, "predict_batch", None)
        commands = batch(scaled) if callable(batch) else [self.policy.predict(r) for r in scaled]
        return np.stack([body.env_action(body.force(c))
                         for body, c in zip(self._rows, commands, strict=True)])  # fmt: skip

    def __repr__(self) -> str:
        return f"BodyOperator({self.name!r}, params={self.params})"
