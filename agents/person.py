"""People with an arm and a mind of their own: a route they hold, a guide they rely on in part.

A person co-manipulating the robot knows where the object goes (the task they were given)
and what the furniture looks like, so they plan a reach of their own and pull the robot's
wrist along it with their arm. They feel the assistance force at the wrist and give way to
it by a degree of their own: some follow the guide, some hold their plan against it. And a
few change their mind on the way. Build one with :func:`make_person`.

The model, per person (:class:`PersonParams`; literature ranges in :data:`RANGES`):

* **Intent and route.** The intent is one of the env's tasks (:attr:`Person.intent`, the
  task's name). The route is the person's own, planned from the scene's geometry
  (:class:`agents.scene_map.SceneMap`), never from the guides: out of the compartment the
  object is in (if any), through a mid point that bows level away from the obstacles by
  ``route_bow`` plus a habit of the person's own, to an approach point in front of the
  goal's opening, and in. Via points scatter with s.d. ``route_scatter`` afresh in every
  episode (trial-to-trial variability of via points, van Beers, Haggard & Wolpert, J.
  Neurophysiol. 2004) and the route is redrawn until it clears the scene. It is followed
  with minimum-jerk timing (Flash & Hogan, J. Neurosci. 1985) at the mean speed ``speed``.
* **The arm** is an impedance about the planned point, on the current state
  (:func:`impedance_force`): F = K_h (x_plan − x) + D_h (ẋ_plan − ẋ), with K_h =
  ``arm_stiffness`` (200-1000 N/m during reaching: Mussa-Ivaldi, Hogan & Bizzi, J.
  Neurosci. 1985; Burdet et al., Nature 2001) and D_h from ``arm_damping_ratio``
  (:func:`arm_damping`); signal-dependent noise of s.d. ``signal_noise`` × ‖F‖ (Harris &
  Wolpert, Nature 1998); the force saturates at ``max_force`` (20-35 N).
* **Delay.** Muscle viscoelasticity acts at once; everything voluntary sees the world
  ``delay`` late (visual feedback, 100-200 ms): the start of the reach, yielding to the
  guide, the decision to correct, and acting on a change of mind.
* **Reliance** r (``reliance``, 0-1; the reliance gain of driver models for haptic shared
  control, Abbink, Mulder & Boer, Cogn. Tech. Work 2012): the planned point gives way
  toward where the assistance pulls (the felt force in the observation, times the env's
  ``max_force``), by the fraction r of the way that ends the arm's resistance to the pull
  (:func:`give_target`, :func:`yield_step`): r = 1 follows the guide fully, r = 0 holds the
  plan, and in between the arm holds its plan against the guide with the effective
  stiffness (1 − r) K_h.
* **A change of mind** (``change_of_mind``, the probability per episode): the person first
  intends another of the env's tasks, and at a random time switches to the episode's own,
  re-planning the route from the planned point there.

Every setting of the env comes from the env: the operator is bound to it with
:meth:`Person.bind` (the benchmark, the trainers' evaluation and
:func:`pvf_gym.benchmark.operator.check_operator` call it after building the operator and
before the first reset), which reads ``max_force``, ``dt``, the tasks with their goals, and
the scene.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.planning import PlannedPath
from agents.scene_map import SceneMap
from pvf_gym.conventions import OBS_FORCE, OBS_GOAL, OBS_VELOCITY, OBS_WRIST

FloatArray = NDArray[np.float64]
Range = tuple[float, float]

RANGES: dict[str, Range] = {
    "arm_stiffness": (200.0, 1000.0),
    "arm_damping_ratio": (0.2, 1.0),
    "reliance": (0.0, 1.0),
    "speed": (0.05, 1.0),
    "delay": (0.10, 0.20),
    "max_force": (20.0, 35.0),
    "change_of_mind": (0.0, 1.0),
    "route_scatter": (0.0, 0.05),
    "route_bow": (0.0, 0.15),
    "signal_noise": (0.0, 0.2),
}
"""The valid range of every parameter (units and sources in :class:`PersonParams`).

A value given to :func:`make_person` outside its range is a ``ValueError``."""

DRAW_RANGES: dict[str, Range] = {
    **RANGES,
    "speed": (0.15, 0.35),
    "change_of_mind": (0.0, 0.2),
    "route_scatter": (0.005, 0.02),
    "route_bow": (0.0, 0.06),
    "signal_noise": (0.02, 0.10),
}
"""Built-in ranges a parameter left out is drawn from (uniformly), uncalibrated.

K_h, r, the delay and the force limit are drawn from their literature ranges; the route
and speed ranges are what ``scripts/calibrate_population.py`` fits (the shipped
``assets/population.json`` holds the fitted ones, used by :func:`make_people`)."""

ARM_MASS = 1.5
"""Effective endpoint mass of the human arm, kg (about 1-2 kg; Tsuji et al., Biol.
Cybern. 1995), the mass the damping ratio refers to."""
YIELD_TIME = 0.1
"""Time constant of the planned point's giving way to the guide, s (a voluntary
adaptation, on top of the reaction delay)."""
ENDPOINT_SCATTER = 0.003
"""S.d. of where a person aims at the goal, m (endpoint variability, van Beers 2004)."""
SWITCH_WINDOW = (0.1, 0.6)
"""When a change of mind is decided, as a fraction of the first plan's duration."""
CORRECTION_DISTANCE = 0.02
"""How far from the goal a resting hand must be for the person to reach again, m."""
RESTING_SPEED = 0.05
"""Below this hand speed a person judges that their reach is over, m/s."""
NEAR_GOAL = 0.10
"""Within this distance of the goal, with nothing in between, a reach is a straight line, m."""
MAX_CORRECTIONS = 3
"""Corrective reaches a person makes before giving up."""
ROUTE_TRIES = 8
"""Draws of an episode's scattered via points before falling back to the unscattered ones."""
MIN_DURATION = 0.3
"""Shortest planned reach, s."""


@dataclass(frozen=True)
class PersonParams:
    """One person; each value must lie in its :data:`RANGES` entry.

    Attributes:
        arm_stiffness: K_h, endpoint stiffness of the arm, N/m (200-1000 N/m during reaching:
            Mussa-Ivaldi, Hogan & Bizzi 1985; Burdet et al. 2001).
        arm_damping_ratio: ζ of the arm's endpoint impedance with :data:`ARM_MASS`,
            dimensionless (0.2-1.0; Tsuji et al. 1995 report damping of a few tens of N·s/m).
        reliance: r, how far the planned point gives way to the guide, 0 (holds the plan)
            to 1 (follows the guide) (Abbink, Mulder & Boer 2012).
        speed: mean hand speed along the planned route, m/s (0.05-1.0).
        delay: latency of everything voluntary, s (100-200 ms visual feedback delay).
        max_force: the largest force the person applies, N (20-35 N).
        change_of_mind: probability per episode that the person first intends another task
            and switches to the episode's own on the way (0-1).
        route_scatter: s.d. of the via points' placement, per episode, and of the person's
            own habit, m (0-5 cm; van Beers, Haggard & Wolpert 2004).
        route_bow: how far the route's mid point bows away from the obstacles, m (0-15 cm).
        signal_noise: s.d. of the motor noise per newton of force, dimensionless (0-0.2;
            coefficients of variation of a few percent, Jones, Hamilton & Wolpert 2002).
    """

    arm_stiffness: float = 500.0
    arm_damping_ratio: float = 0.6
    reliance: float = 0.5
    speed: float = 0.25
    delay: float = 0.15
    max_force: float = 28.0
    change_of_mind: float = 0.0
    route_scatter: float = 0.01
    route_bow: float = 0.03
    signal_noise: float = 0.05

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            check_param(name, value)

    @property
    def arm_damping(self) -> float:
        """D_h, N·s/m (see :func:`arm_damping`)."""
        return arm_damping(self.arm_stiffness, self.arm_damping_ratio)


PARAM_NAMES = tuple(f.name for f in fields(PersonParams))
"""The parameters, in draw order (the ``users.csv`` columns)."""


def check_param(name: str, value: Any) -> float:
    """``value`` as a float if ``name`` is a parameter and ``value`` lies in its range."""
    if name not in RANGES:
        raise ValueError(f"unknown person parameter {name!r}; valid: {', '.join(RANGES)}")
    lo, hi = RANGES[name]
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}={value!r} is not a number; valid range [{lo:g}, {hi:g}]") from exc
    if not (math.isfinite(number) and lo <= number <= hi):
        raise ValueError(f"{name}={value!r} is out of its range [{lo:g}, {hi:g}]")
    return number


def arm_damping(stiffness: float, ratio: float, mass: float = ARM_MASS) -> float:
    """D_h = 2 ζ √(K_h m), N·s/m: the damping of a mass-spring of damping ratio ζ."""
    return 2.0 * ratio * math.sqrt(stiffness * mass)


def impedance_force(
    stiffness: float,
    damping: float,
    x_plan: FloatArray,
    v_plan: FloatArray,
    x: FloatArray,
    v: FloatArray,
) -> FloatArray:
    """F = K_h (x_plan − x) + D_h (ẋ_plan − ẋ), N: the arm's endpoint impedance.

    The arm's viscoelasticity about the planned point (Hogan 1985; values as in Burdet et
    al., Nature 2001), on the current state: it has no voluntary delay.
    """
    return stiffness * (x_plan - x) + damping * (v_plan - v)


def give_target(
    felt: FloatArray, plan: FloatArray, wrist: FloatArray, reliance: float
) -> FloatArray:
    """Where the planned point goes to give way to the felt force, as an offset from it, m.

    û = F_a / ‖F_a‖ is where the assistance pulls; d = û·(x − x_plan) is how far it has drawn
    the wrist beyond the person's own route that way (both as seen, a delay ago). Giving
    way fully moves the plan by max(d, 0) û, to the wrist along û, so the arm no longer
    resists the pull (and is unchanged across it); a person of reliance r goes the fraction
    r of that: r max(d, 0) û. r = 1 yields fully, r = 0 holds the plan; in between the arm
    holds its plan against the guide with the effective stiffness (1 − r) K_h. After the
    reliance gain of haptic shared control driver models (Abbink, Mulder & Boer 2012).
    Zero with no felt force.
    """
    norm = float(np.linalg.norm(felt))
    if norm <= 1e-9:
        return np.zeros(3)
    u = felt / norm
    return reliance * max(float(u @ (wrist - plan)), 0.0) * u


def yield_step(
    offset: FloatArray, target: FloatArray, dt: float, tau: float = YIELD_TIME
) -> FloatArray:
    """The planned point's offset after one step toward its :func:`give_target`, m.

    δ' = δ + dt/τ (δ* − δ): a first-order approach with the time constant τ of a voluntary
    adaptation, on the delayed observation (the delay is the caller's).
    """
    return offset + (dt / tau) * (target - offset)


def signal_dependent_noise(
    rng: np.random.Generator, force: FloatArray, coefficient: float
) -> FloatArray:
    """Isotropic noise of total s.d. ``coefficient`` × ‖force‖, N (Harris & Wolpert 1998)."""
    sd = coefficient * float(np.linalg.norm(force)) / math.sqrt(3.0)
    return rng.normal(0.0, 1.0, 3) * sd


def saturate(force: FloatArray, limit: float) -> FloatArray:
    """``force`` scaled down to norm ``limit`` if longer (a person's strength)."""
    norm = float(np.linalg.norm(force))
    return force * (limit / norm) if norm > limit else force


def minimum_jerk_duration(length: float, speed: float) -> float:
    """Duration of a reach of ``length`` m at mean speed ``speed`` m/s, at least 0.3 s."""
    return max(length / speed, MIN_DURATION)


def draw_params(
    rng: np.random.Generator,
    given: Mapping[str, Any] | None = None,
    ranges: Mapping[str, Range] | None = None,
) -> PersonParams:
    """A person: the ``given`` values (checked), the rest drawn uniformly from ``ranges``.

    Draws are taken for every parameter in :data:`PARAM_NAMES` order whether given or not,
    so fixing one parameter leaves the others of the same seed unchanged.
    """
    given = dict(given or {})
    for name in given:
        if name not in RANGES:
            raise ValueError(f"unknown person parameter {name!r}; valid: {', '.join(RANGES)}")
    draw = {**DRAW_RANGES, **(ranges or {})}
    values: dict[str, float] = {}
    for name in PARAM_NAMES:
        drawn = float(rng.uniform(*draw[name]))
        values[name] = check_param(name, given[name]) if name in given else drawn
    return PersonParams(**values)


class Person:
    """A person as an operator: ``bind(env)``, ``reset(seed)``, ``__call__(obs, info)``.

    Args:
        params: the person.
        habit: the person's own displacement of their route's mid point, m (3,).
        name: a label for tables.

    Read-only attributes: :attr:`intent` (the task the person means now), :attr:`route` (the
    current plan's via points), :attr:`give` (how far the plan has given way to the guide),
    :attr:`planned_point` (where the arm pulled toward at the last
    step, after giving way), ``params``.
    """

    def __init__(
        self, params: PersonParams, habit: FloatArray | None = None, name: str = "person"
    ) -> None:
        self.params = params
        self.habit = np.zeros(3) if habit is None else np.asarray(habit, dtype=np.float64)
        self.name = name
        self._bound = False
        self.reset()

    def __repr__(self) -> str:
        return f"Person(name={self.name!r}, params={self.params})"

    # ------------------------------------------------------------------ the env's settings
    def bind(self, env: Any) -> None:
        """Learn the env's ``max_force``, ``dt``, tasks with their goals, and its scene."""
        base = env.unwrapped
        self.max_force = float(base.max_force)
        self.dt = float(base.dt)
        self.tasks = tuple(base.tasks)
        self.goals = {t: np.asarray(base.task_goal(t), dtype=np.float64) for t in self.tasks}
        self.scene_map = SceneMap.from_scene(base.scene)
        self.delay_steps = int(round(self.params.delay / self.dt))
        self._bound = True

    @property
    def intent(self) -> str | None:
        """The task the person means now (after a change of mind, the new one)."""
        return self._intent

    @property
    def route(self) -> FloatArray | None:
        """The via points of the current plan, (P, 3) m; None before the first step."""
        return None if self._via is None else self._via.copy()

    @property
    def give(self) -> FloatArray:
        """How far the planned point has given way to the guide (:func:`yield_step`), m."""
        return self._offset.copy()

    @property
    def planned_point(self) -> FloatArray:
        """Where the arm pulled toward at the last step: the plan plus its give, m."""
        return self._planned_point.copy()

    # ------------------------------------------------------------------ episodes
    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; ``seed`` fixes this episode's route, timing and noise."""
        self._rng = np.random.default_rng(seed)
        self._t = 0.0
        self._plan: PlannedPath | None = None
        self._via: FloatArray | None = None
        self._intent: str | None = None
        self._final: str | None = None
        self._switch_time = math.inf
        self._corrections = 0
        self._offset = np.zeros(3)
        self._planned_point = np.zeros(3)
        self._seen: deque[NDArray[np.float64]] = deque()
        self._changes = bool(self._rng.uniform() < self.params.change_of_mind)
        self._switch_fraction = float(self._rng.uniform(*SWITCH_WINDOW))

    def _start(self, obs: FloatArray, info: Mapping[str, Any]) -> None:
        """The first call of an episode: the intent, the first plan, the change of mind."""
        goal = obs[OBS_GOAL]
        task = info.get("task")
        if task not in self.goals:
            task = min(self.goals, key=lambda t: float(np.linalg.norm(self.goals[t] - goal)))
        self._final = str(task)
        others = [t for t in self.tasks if t != task]
        first = (
            str(others[int(self._rng.integers(len(others)))]) if self._changes and others else task
        )
        self._intent = first
        x = obs[OBS_WRIST]
        self._plan = self._new_plan(x, self.goals[first], self.params.delay)
        if first != task:
            self._switch_time = self._plan.start_time + self._switch_fraction * self._plan.duration

    def via_points(self, start: FloatArray, goal: FloatArray) -> FloatArray:
        """The person's route from ``start`` to ``goal`` this episode: (P, 3) wrist positions.

        Out of the compartment (if the object is in one), a bowed mid point, the approach
        point in front of the goal's opening, the aimed goal. Via points scatter by
        ``route_scatter``; a draw that does not clear the scene is redrawn, and after
        :data:`ROUTE_TRIES` the unscattered route is taken.
        """
        m = self.scene_map
        p = self.params
        if float(np.linalg.norm(goal - start)) < NEAR_GOAL and m.clear(start, goal):
            return np.array([start, goal + self._rng.normal(0.0, ENDPOINT_SCATTER, 3)])
        exit_ = m.exit_point(start)
        approach = m.exit_point(goal)
        mid = 0.5 * (exit_ + approach) + self._bow(exit_, approach)
        base = [start] + ([exit_] if np.linalg.norm(exit_ - start) > 1e-6 else []) + [mid, approach]
        fixed = len(base) - 2
        for _ in range(ROUTE_TRIES):
            points = np.array(base)
            points[fixed:] += self._rng.normal(0.0, p.route_scatter, (2, 3))
            points[fixed] += self.habit
            aim = goal + self._rng.normal(0.0, ENDPOINT_SCATTER, 3)
            route = np.vstack([points, aim])
            if m.route_clear(route[fixed - 1 : -1]):
                return route
        return np.vstack([base, goal])

    def _bow(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """The mid point's bow away from the obstacles, ``route_bow`` long (a habit of caution).

        Away from the obstacles' box centre, level (people carry a load around furniture,
        not over it) and across the segment a→b; if the straight
        segment a→b does not clear the scene, the smallest bow that makes both halves
        clear (searched over directions across the segment) is added to it.
        """
        m = self.scene_map
        mid = 0.5 * (a + b)
        axis = b - a
        axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
        away = mid - 0.5 * (m.lower + m.upper)
        away -= m.up * float(away @ m.up)
        away -= axis * float(away @ axis)
        norm = float(np.linalg.norm(away))
        away = away / norm if norm > 1e-9 else np.zeros(3)
        bow = self.params.route_bow * away
        if m.clear(a, mid + bow) and m.clear(mid + bow, b):
            return bow
        helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        angles = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
        for size in np.arange(0.05, 0.6, 0.05):
            for angle in sorted(
                angles, key=lambda q: -float((np.cos(q) * e1 + np.sin(q) * e2) @ away)
            ):
                extra = size * (np.cos(angle) * e1 + np.sin(angle) * e2)
                v = mid + bow + extra
                if m.clear(a, v) and m.clear(v, b):
                    return bow + extra
        return bow

    def _new_plan(self, start: FloatArray, goal: FloatArray, start_time: float) -> PlannedPath:
        """A minimum-jerk plan along :meth:`via_points` at the person's speed."""
        via = self.via_points(np.asarray(start, dtype=np.float64), goal)
        self._via = via
        length = float(np.sum(np.linalg.norm(np.diff(via, axis=0), axis=1)))
        return PlannedPath(via, minimum_jerk_duration(length, self.params.speed), start_time)

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        if not self._bound:
            raise RuntimeError(
                f"{self.name}: call bind(env) before the first step, so the person knows the "
                "env's max_force, dt, tasks and scene (the benchmark does this itself)"
            )
        now = np.asarray(obs, dtype=np.float64)
        self._seen.append(now)
        while len(self._seen) > self.delay_steps + 1:
            self._seen.popleft()
        seen = self._seen[0]
        if self._plan is None:
            self._start(now, info)
        assert self._plan is not None and self._final is not None
        p = self.params
        if self._intent != self._final and self._t >= self._switch_time + p.delay:
            here, _ = self._plan.at(self._t)
            self._intent = self._final
            self._plan = self._new_plan(here + self._offset, self.goals[self._final], self._t)
            self._offset = np.zeros(3)
        elif self._should_correct(seen):
            self._plan = self._new_plan(seen[OBS_WRIST], self.goals[self._final], self._t)
            self._offset = np.zeros(3)
            self._corrections += 1

        felt = seen[OBS_FORCE] * self.max_force
        plan_then, _ = self._plan.at(self._t - p.delay)
        target = give_target(felt, plan_then, seen[OBS_WRIST], p.reliance)
        self._offset = yield_step(self._offset, target, self.dt)
        x_plan, v_plan = self._plan.at(self._t)
        self._planned_point = x_plan + self._offset
        force = impedance_force(p.arm_stiffness, p.arm_damping, self._planned_point, v_plan,
                                now[OBS_WRIST], now[OBS_VELOCITY])  # fmt: skip
        force = force + signal_dependent_noise(self._rng, force, p.signal_noise)
        force = saturate(force, p.max_force)
        self._t += self.dt
        return np.clip(force / self.max_force, -1.0, 1.0).astype(np.float32)

    def _should_correct(self, seen: FloatArray) -> bool:
        """Whether the hand, as last seen, rests away from the goal after the plan: reach again."""
        assert self._plan is not None and self._final is not None
        return (
            self._intent == self._final
            and self._corrections < MAX_CORRECTIONS
            and self._t >= self._plan.end_time + self.params.delay
            and float(np.linalg.norm(self.goals[self._final] - seen[OBS_WRIST]))
            > CORRECTION_DISTANCE
            and float(np.linalg.norm(seen[OBS_VELOCITY])) < RESTING_SPEED
        )

    def parameters(self) -> dict[str, float]:
        """The person's parameters by name (the ``users.csv`` columns)."""
        return asdict(self.params)


def make_person(
    seed: int | Sequence[int] | np.random.SeedSequence | None = 0,
    env: Any | None = None,
    name: str = "person",
    ranges: Mapping[str, Range] | None = None,
    **params: float,
) -> Person:
    """A person with the given parameters; any left out are drawn from their ranges with ``seed``.

    ``params`` are named as in :class:`PersonParams` (``arm_stiffness``, ``arm_damping_ratio``,
    ``reliance``, ``speed``, ``delay``, ``max_force``, ``change_of_mind``, ``route_scatter``,
    ``route_bow``, ``signal_noise``); a value outside its :data:`RANGES` entry is a
    ``ValueError`` naming it and its range. ``ranges`` replaces draw ranges (default: the
    shipped population's, :func:`default_ranges`). ``env``: bind the person to it now (else
    the benchmark binds it).
    """
    rng = np.random.default_rng(seed)
    person_params = draw_params(rng, params, default_ranges() if ranges is None else ranges)
    habit = rng.normal(0.0, person_params.route_scatter, 3)
    person = Person(person_params, habit=habit, name=name)
    if env is not None:
        person.bind(env)
    return person


POPULATION_FILE = "population.json"
"""The shipped file whose ``"people"`` section holds the calibrated draw ranges."""


def check_ranges(ranges: Mapping[str, Any], where: str) -> dict[str, Range]:
    """Draw ranges as ``{name: (low, high)}``, each inside its :data:`RANGES` entry.

    A ``ValueError`` naming ``where``, the parameter and its valid range otherwise.
    """
    out: dict[str, Range] = {}
    for name, value in ranges.items():
        if name not in RANGES:
            raise ValueError(
                f"{where}: unknown person parameter {name!r}; valid: {', '.join(RANGES)}"
            )
        lo, hi = RANGES[name]
        if not (isinstance(value, list | tuple) and len(value) == 2):
            raise ValueError(f"{where}: range of {name!r} must be [low, high], got {value!r}")
        a, b = float(value[0]), float(value[1])
        if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
            raise ValueError(
                f"{where}: range of {name!r} is {[a, b]}; it must lie in [{lo:g}, {hi:g}] "
                "with low <= high"
            )
        out[name] = (a, b)
    return out


def default_ranges() -> dict[str, Range]:
    """The draw ranges of the shipped population: :data:`DRAW_RANGES` with the calibrated ones.

    Read from the ``"people"`` section of ``assets/population.json`` (written by
    ``scripts/calibrate_population.py``); the built-in ranges where it has none.
    """
    import json

    from pvf_gym.paths import asset_path

    try:
        path = asset_path(POPULATION_FILE)
    except FileNotFoundError:
        return dict(DRAW_RANGES)
    try:
        people = json.loads(path.read_text(encoding="utf-8")).get("people", {})
        fitted = check_ranges(dict(people.get("ranges", {})), str(path))
    except (OSError, AttributeError, TypeError, ValueError) as exc:
        raise ValueError(f"bad population file {path}: {exc}") from exc
    return {**DRAW_RANGES, **fitted}


def make_people(n: int, seed: int = 0, ranges: Mapping[str, Range] | None = None) -> list[Person]:
    """``n`` people ``user0 .. user{n-1}``, reproducible from ``seed``, from the shipped ranges.

    Person i is ``make_person(seed=[seed, i])``-like: drawn from its own seed sequence, so
    person i is the same whatever ``n``.
    """
    if n < 1:
        raise ValueError(f"population size n={n} must be >= 1")
    draw = default_ranges() if ranges is None else {**DRAW_RANGES, **ranges}
    return [person_of_seed(np.random.SeedSequence([seed, i]), draw, f"user{i}") for i in range(n)]


def person_of_seed(seed: np.random.SeedSequence, ranges: Mapping[str, Range], name: str) -> Person:
    """One person of a population: parameters, then habit, from ``seed``."""
    rng = np.random.default_rng(seed)
    person_params = draw_params(rng, None, ranges)
    return Person(person_params, habit=rng.normal(0.0, person_params.route_scatter, 3), name=name)


def population_member(index: int, n: int = 4, seed: int = 0) -> Person:
    """Person ``index`` of ``make_people(n, seed)``: the benchmark's ``--operators population``.

    Workers rebuild operators from such import paths and arguments instead of receiving
    live objects.
    """
    if not 0 <= index < n:
        raise ValueError(f"user index {index} out of range for a population of {n}")
    return person_of_seed(np.random.SeedSequence([seed, index]), default_ranges(), f"user{index}")
