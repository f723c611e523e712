"""A route-following teacher: the scripted operator a trained policy first imitates.

Reinforcement learning alone did not find the unguided placement under a person's
limits (PPO from scratch, 0.4-1.8M steps: 0-70 % success in "none", see the README):
it ended against the shelf or stopped short of the goal. A person who has been shown
the task knows its route. This teacher is that person,
reduced to what a policy can imitate exactly:

* it acts on the **same delayed observation** the policy sees (wrist, velocity and goal
  ``delay_s`` old) and predicts the present wrist as x + ẋ·delay;
* it follows the **task's route as a person plans it** from the scene's geometry, never
  the guides (:meth:`RouteTeacher.from_env`: :meth:`agents.person.Person.via_points` from
  the home wrist, unscattered), chosen as the route whose end is nearest the observed
  goal, so it needs no task label and works for any scene and library;
* pure pursuit along it: a carrot ``lookahead`` m ahead of the wrist's closest point,
  a speed along the tangent that falls off as √(2 a · distance to go), and at the end
  the goal itself, pulled with F = K (carrot − x̂) + D (v_des − ẋ), saturated at the
  force limit.

It is a Markov function of the observation, so a policy network can represent it and
behaviour cloning can match it; the person's limits (rate, norm, the arm's damping) are
applied afterwards by :class:`~agents.limits.LimitState`, as to the policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.person import Person, PersonParams
from agents.scene_map import home_wrist
from pvf_gym.benchmark.operator import bind_operator
from pvf_gym.conventions import DEFAULT_MAX_FORCE, OBS_GOAL, OBS_VELOCITY, OBS_WRIST

FloatArray = NDArray[np.float64]


class RouteTeacher:
    """Pure pursuit along the route of the observed goal; see the module docstring.

    Args:
        routes: one (M, 3) polyline per task, ending at (or near) its goal.
        delay_s: how old the observations are, s (the velocity prediction's horizon).
        stiffness, damping: the pull K (N/m) toward the carrot and D (N·s/m) on the
            velocity error.
        lookahead: carrot distance ahead of the closest route point, m.
        speed: cruise speed along the route, m/s.
        braking: deceleration of the speed profile near the goal, m/s².
        force_limit: largest commanded force, N.
        max_force: the env's ``max_force``, N per unit action.
    """

    def __init__(
        self,
        routes: list[FloatArray],
        delay_s: float = 0.15,
        stiffness: float = 300.0,
        damping: float = 10.0,
        lookahead: float = 0.05,
        speed: float = 0.2,
        braking: float = 0.8,
        force_limit: float = 30.0,
        max_force: float = DEFAULT_MAX_FORCE,
    ) -> None:
        if not routes:
            raise ValueError("RouteTeacher needs at least one route")
        self.routes = [np.asarray(r, dtype=np.float64) for r in routes]
        for i, route in enumerate(self.routes):
            if route.ndim != 2 or route.shape[1] != 3 or len(route) < 2:
                raise ValueError(f"route {i} must be (M>=2, 3) points, got {route.shape}")
        self._arc = [
            np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))] for r in self.routes
        ]
        self._ends = np.array([r[-1] for r in self.routes])
        self.delay_s = float(delay_s)
        self.stiffness, self.damping = float(stiffness), float(damping)
        self.lookahead, self.speed, self.braking = float(lookahead), float(speed), float(braking)
        self.force_limit, self.max_force = float(force_limit), float(max_force)

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> RouteTeacher:
        """The teacher of ``env``'s tasks: routes planned from the scene, never the guides.

        Each task's route is the one a person of the default parameters plans from the
        home wrist to its goal (:meth:`agents.person.Person.via_points`, no scatter and no
        habit, the endpoint aim drawn from a fixed seed): the scene's furniture
        (:mod:`agents.scene_map`) and the task's goal are all it reads.
        """
        base = env.unwrapped
        person = Person(PersonParams(route_scatter=0.0))
        bind_operator(person, env)
        start = home_wrist(base.scene)
        rng = np.random.default_rng(0)
        routes = [person.via_points(start, person.goals[task], rng) for task in base.tasks]
        return cls(routes, max_force=float(base.max_force), **kwargs)

    name = "route_teacher"
    metadata: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the teacher is a function of the observation."""

    def predict(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """The command for one observation: the policy interface a ``LimitedOperator`` wraps."""
        return self(obs, {})

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The commanded force for the (delayed) observation, in units of ``max_force``."""
        x = obs[OBS_WRIST].astype(np.float64)
        v = obs[OBS_VELOCITY].astype(np.float64)
        goal = obs[OBS_GOAL].astype(np.float64)
        k = int(np.argmin(np.linalg.norm(self._ends - goal, axis=1)))
        here = x + v * self.delay_s
        carrot, v_des = self._pursuit(self.routes[k], self._arc[k], here, goal)
        force = self.stiffness * (carrot - here) + self.damping * (v_des - v)
        norm = float(np.linalg.norm(force))
        if norm > self.force_limit:
            force *= self.force_limit / norm
        return np.clip(force / self.max_force, -1.0, 1.0).astype(np.float32)

    def plan_command(self, obs: NDArray[np.float32], reach: float) -> NDArray[np.float32]:
        """The command of a :class:`agents.body.HumanBody` policy that pursues the route.

        The planned point at the carrot (the goal near the end): its offset from the wrist
        as seen, in units of ``reach`` m, clipped to [-1, 1]. The person's arm then pulls
        toward it with its own stiffness and damping, so the teacher's gains play no part.
        """
        x = obs[OBS_WRIST].astype(np.float64)
        v = obs[OBS_VELOCITY].astype(np.float64)
        goal = obs[OBS_GOAL].astype(np.float64)
        k = int(np.argmin(np.linalg.norm(self._ends - goal, axis=1)))
        carrot, _ = self._pursuit(self.routes[k], self._arc[k], x + v * self.delay_s, goal)
        return np.clip((carrot - x) / reach, -1.0, 1.0).astype(np.float32)

    def _pursuit(
        self, route: FloatArray, arc: FloatArray, x: FloatArray, goal: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The carrot ahead of ``x``'s closest route point and the desired velocity."""
        seg = route[1:] - route[:-1]
        seg_len = np.maximum(np.linalg.norm(seg, axis=1), 1e-12)
        t = np.clip(np.einsum("ij,ij->i", x - route[:-1], seg) / seg_len**2, 0.0, 1.0)
        closest = route[:-1] + t[:, None] * seg
        i = int(np.argmin(np.linalg.norm(closest - x, axis=1)))
        s = arc[i] + t[i] * seg_len[i]
        if arc[-1] - s < self.lookahead:
            return goal, np.zeros(3)
        s_carrot = s + self.lookahead
        j = int(np.clip(np.searchsorted(arc, s_carrot) - 1, 0, len(seg) - 1))
        carrot = route[j] + (s_carrot - arc[j]) / seg_len[j] * seg[j]
        to_go = arc[-1] - s + float(np.linalg.norm(goal - route[-1]))
        speed = min(self.speed, float(np.sqrt(2.0 * self.braking * to_go)))
        return carrot, speed * seg[j] / seg_len[j]
