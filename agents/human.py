"""Scripted human operators: a planned reach tracked by an arm with human impedance.

A person co-manipulating the robot knows where the object goes (the goal in the
observation) and what the cupboard looks like, so they plan a reach of their own: in
front of the intended compartment, then in. Their hand then pulls the robot's wrist
along that plan through the arm's impedance. Only what a person has is used: the
observed wrist state and goal, and the force felt at the wrist (the assistance force in
the observation), never the guides' internals.

The model, per person (:class:`HumanParams`, drawn by :func:`make_population`):

* **Style** (drawn per person with :data:`STYLE_PROBABILITIES`), how they plan:

  - ``"planned"``: a cubic spline through the start, a mid point that bows away from
    the cupboard front by ``detour``, an approach point in front of the compartment and
    the goal;
  - ``"straight"``: the careless straight reach from the start to the goal, through the
    side wall if nothing stops it;
  - ``"detour"``: the planned route with a wide, cautious bow (``detour`` 6-12 cm);
  - ``"stop_and_go"``: the planned route cut into 2-4 separate minimum-jerk strokes with
    pauses (``pause``) between them, as in slow, visually guided reaches (Milner, Exp.
    Brain Res. 1992; Novak, Miller & Houk, Exp. Brain Res. 2002);
  - ``"forceful"``: the planned route with a stiffer arm and a higher force limit
    (co-contraction raises endpoint stiffness, Burdet et al., Nature 2001), strong enough
    to pull the wrist off a 700 N/m guide where the plan and the guide disagree;
  - ``"mind_changer"``: first heads for the other shelf and switches to the observed goal
    after ``switch_fraction`` of that first plan (0.05-0.35: early to late).

* **Variability**: the via-points are placed with s.d. ``precision`` and the aim point
  with s.d. ``endpoint_precision``, afresh in every episode (trial-to-trial variability of
  via-points and endpoints, e.g. van Beers, Haggard & Wolpert, J. Neurophysiol. 2004);
  minimum-jerk timing (Flash & Hogan 1985) at the person's speed, ±10 % per episode.
* **Arm**: endpoint impedance F = K (x_d − x) + D (ẋ_d − ẋ), with K and D in the ranges
  measured for human arms during reaching (stiffness a few hundred N/m, damping some
  tens of N·s/m; e.g. Burdet et al., Nature 2001; Tsuji et al., Biol. Cybern. 1995).
  The impedance is the arm's own viscoelasticity and short-latency reflexes, so it acts
  on the current state; the **reaction delay** (100-200 ms) is that of voluntary
  decisions: when the motion starts, and when a change of mind is acted on.
* **Noise**: signal-dependent motor noise whose s.d. is proportional to the force
  command (Harris & Wolpert, Nature 1998; coefficients of variation of a few percent in
  isometric force, Jones, Hamilton & Wolpert, J. Neurophysiol. 2002), physiological
  tremor (8-12 Hz, under a newton) and slow, force-independent motor noise.
* **Strength**: the force saturates at the person's limit.

The ranges live in ``assets/population.json``, written by
``scripts/calibrate_population.py`` from the paper's unassisted results only;
:data:`PARAM_RANGES`, :data:`STYLE_RANGES` and :data:`STYLE_PROBABILITIES` are the
uncalibrated built-in fallback.

Special users: :func:`make_naive` reaches in a straight line to the goal (the careless
push of the scene design), :func:`make_mind_changer` starts toward the other shelf and
switches to the observed goal part-way.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.planning import PlannedPath, SubMovementPath
from pvf_gym.benchmark.operator import BoundOperator, EnvFacts
from pvf_gym.conventions import (
    DEFAULT_MAX_FORCE,
    OBS_GOAL,
    OBS_VELOCITY,
    OBS_WRIST,
    OPERATOR_DT,
)
from pvf_gym.files import write_json_atomic

FloatArray = NDArray[np.float64]
Range = tuple[float, float]

ENV_DT = OPERATOR_DT
"""Operator period of ``pvf_gym/Cupboard-v0`` (50 Hz), s."""
MAX_FORCE = DEFAULT_MAX_FORCE
"""The env's default ``max_force``: newtons per unit action."""
APPROACH_OFFSET = np.array([-0.17, -0.03, 0.0])
"""Where a person lines the object up before pushing it in: in front of the goal, m."""
BULGE_DIRECTION = np.array([-1.0, 0.0, 0.0])
"""The direction in which a planned route's mid point bows: away from the cupboard front."""

STYLES = ("planned", "straight", "detour", "stop_and_go", "forceful", "mind_changer")
"""The planning styles a scripted person can have (see the module docstring)."""

POPULATION_FILE = "population.json"
"""The calibrated ranges in ``assets/``, the default of :func:`make_population`."""
FORMAT_VERSION = 1
"""Version of the ranges file's layout; a file with another one is refused."""


@dataclass(frozen=True)
class HumanParams:
    """One person. Ranges are those :func:`make_population` draws from.

    Attributes:
        style: how the person plans, one of :data:`STYLES`.
        speed: mean hand speed along the planned path, m/s.
        precision: standard deviation of where the person places their via-points, m.
        endpoint_precision: standard deviation of where they aim at the goal, m.
        stiffness: arm endpoint stiffness K, N/m.
        damping: arm endpoint damping D, N·s/m.
        reaction_delay: latency of voluntary decisions, s.
        tremor_amplitude: physiological tremor force amplitude, N.
        tremor_frequency: tremor frequency, Hz.
        motor_noise: standard deviation of slow, force-independent motor noise, N.
        signal_noise: signal-dependent noise: s.d. of the noise per newton of command.
        force_limit: largest force the person applies, N.
        detour: how far the mid point of a planned route bows away from the cupboard, m.
        lift: how much higher than the straight line the person carries the object at the
            mid point of a planned route (a habit of their own, not the teacher's), m.
        pause: mean rest between the strokes of a ``"stop_and_go"`` reach, s.
        switch_fraction: for a ``"mind_changer"``, how much of the first plan passes
            before the change of mind (then acted on after the reaction delay).
    """

    style: str = "planned"
    speed: float = 0.3
    precision: float = 0.008
    endpoint_precision: float = 0.004
    stiffness: float = 400.0
    damping: float = 25.0
    reaction_delay: float = 0.15
    tremor_amplitude: float = 0.4
    tremor_frequency: float = 10.0
    motor_noise: float = 0.5
    signal_noise: float = 0.05
    force_limit: float = 28.0
    detour: float = 0.03
    lift: float = 0.0
    pause: float = 0.2
    switch_fraction: float = 0.05

    def __post_init__(self) -> None:
        if self.style not in STYLES:
            raise ValueError(f"HumanParams.style={self.style!r}; valid: {', '.join(STYLES)}")
        for name, value in asdict(self).items():
            if name != "style" and not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"HumanParams.{name}={value!r} must be finite and >= 0")
        if self.speed <= 0.0:
            raise ValueError(f"HumanParams.speed={self.speed!r} must be > 0")
        if not 0.0 < self.switch_fraction < 1.0:
            raise ValueError(f"HumanParams.switch_fraction={self.switch_fraction!r} not in (0, 1)")


NUMERIC_FIELDS = tuple(f.name for f in fields(HumanParams) if f.name != "style")
"""The parameters drawn from ranges, in draw order."""

PARAM_RANGES: dict[str, Range] = {
    "speed": (0.20, 0.40),
    "precision": (0.004, 0.015),
    "endpoint_precision": (0.002, 0.006),
    "stiffness": (250.0, 600.0),
    "damping": (15.0, 35.0),
    "reaction_delay": (0.10, 0.20),
    "tremor_amplitude": (0.2, 0.8),
    "tremor_frequency": (8.0, 12.0),
    "motor_noise": (0.2, 1.0),
    "signal_noise": (0.02, 0.10),
    "force_limit": (20.0, 35.0),
    "detour": (0.02, 0.04),
    "lift": (0.0, 0.03),
    "pause": (0.10, 0.30),
    "switch_fraction": (0.05, 0.35),
}
"""Built-in uniform ranges of each parameter across the population (uncalibrated)."""

STYLE_RANGES: dict[str, dict[str, Range]] = {
    "detour": {"detour": (0.06, 0.12)},
    "forceful": {"stiffness": (600.0, 1000.0), "force_limit": (45.0, 70.0)},
}
"""Ranges that a style replaces: a cautious person bows wide, a forceful one is strong."""

STYLE_PROBABILITIES: dict[str, float] = {
    "planned": 0.35,
    "straight": 0.10,
    "detour": 0.15,
    "stop_and_go": 0.15,
    "forceful": 0.15,
    "mind_changer": 0.10,
}
"""Built-in share of each style in the population (uncalibrated)."""

MOTOR_NOISE_TIME_CONSTANT = 0.2
"""Correlation time of the slow motor noise (an Ornstein-Uhlenbeck process), s."""
STROKES = (2, 4)
"""Fewest and most strokes of a ``"stop_and_go"`` reach, drawn per episode."""
CORRECTION_DISTANCE = 0.02
"""How far from the goal a person's hand may rest before they notice and correct, m."""
BACK_OUT_MARGIN = 0.05
"""A route that starts this much deeper than its approach point first backs straight out, m."""
RESTING_SPEED = 0.05
"""Below this hand speed a person judges that their reach is over, m/s."""
NEAR_GOAL = 0.10
"""Within this distance of the goal a correction is a short straight reach, m."""
MAX_CORRECTIONS = 3
"""How many corrective reaches a person makes before they give up."""


@dataclass(frozen=True)
class PopulationSpec:
    """What a population is drawn from: ranges, style shares and where they came from.

    Attributes:
        ranges: uniform range of every parameter in :data:`NUMERIC_FIELDS`.
        style_probabilities: share of each style (a subset of :data:`STYLES`, summing to 1).
        style_ranges: per style, the ranges it replaces.
        calibration: provenance of a calibrated file (command, targets, fitted values,
            date); empty for the built-in spec.
        source: the file it was read from, or ``"built-in"``.
    """

    ranges: dict[str, Range]
    style_probabilities: dict[str, float]
    style_ranges: dict[str, dict[str, Range]] = field(default_factory=dict)
    calibration: dict[str, Any] = field(default_factory=dict)
    source: str = "built-in"

    def __post_init__(self) -> None:
        _check_spec(self.ranges, self.style_probabilities, self.style_ranges)

    def range_of(self, style: str, name: str) -> Range:
        """The range ``name`` is drawn from for a person of ``style``."""
        return self.style_ranges.get(style, {}).get(name, self.ranges[name])

    def to_json(self) -> dict[str, Any]:
        """The ranges file's content (see :func:`save_population_spec`)."""
        return {
            "format_version": FORMAT_VERSION,
            "ranges": {k: list(v) for k, v in self.ranges.items()},
            "style_probabilities": dict(self.style_probabilities),
            "style_ranges": {
                s: {k: list(v) for k, v in r.items()} for s, r in self.style_ranges.items()
            },
            "calibration": self.calibration,
        }


def _check_range(name: str, value: Any) -> Range:
    if not (isinstance(value, list | tuple) and len(value) == 2):
        raise ValueError(f"range of {name!r} must be [low, high], got {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise ValueError(f"range of {name!r} must be finite with 0 <= low <= high, got {value!r}")
    return lo, hi


def _check_spec(
    ranges: dict[str, Range],
    probabilities: dict[str, float],
    style_ranges: dict[str, dict[str, Range]],
) -> None:
    """Raise ``ValueError`` saying what is wrong with a spec (the caller adds the file name)."""
    missing = sorted(set(NUMERIC_FIELDS) - set(ranges))
    unknown = sorted(set(ranges) - set(NUMERIC_FIELDS))
    if missing or unknown:
        raise ValueError(f"ranges: missing {missing}, unknown {unknown}")
    for name, value in ranges.items():
        _check_range(name, value)
    bad = sorted(set(probabilities) - set(STYLES)) + sorted(set(style_ranges) - set(STYLES))
    if bad:
        raise ValueError(f"unknown styles {bad}; valid: {', '.join(STYLES)}")
    values = list(probabilities.values())
    if not values or any(not (math.isfinite(p) and p >= 0.0) for p in values):
        raise ValueError(f"style_probabilities must be finite and >= 0, got {probabilities}")
    if abs(sum(values) - 1.0) > 1e-6:
        raise ValueError(f"style_probabilities must sum to 1, got {sum(values):.6f}")
    for style, overrides in style_ranges.items():
        for name, value in overrides.items():
            if name not in NUMERIC_FIELDS:
                raise ValueError(f"style_ranges[{style!r}]: unknown parameter {name!r}")
            _check_range(name, value)


def builtin_spec() -> PopulationSpec:
    """The uncalibrated population of :data:`PARAM_RANGES` and friends."""
    return PopulationSpec(
        ranges=dict(PARAM_RANGES),
        style_probabilities=dict(STYLE_PROBABILITIES),
        style_ranges={s: dict(r) for s, r in STYLE_RANGES.items()},
    )


def load_population_spec(path: str | Path) -> PopulationSpec:
    """Read a ranges file; any problem raises ``ValueError`` naming the file."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(raw, dict):
            raise ValueError("top level must be an object")
        if raw.get("format_version") != FORMAT_VERSION:
            raise ValueError(
                f"format_version {raw.get('format_version')!r}, expected {FORMAT_VERSION}"
            )
        ranges = {k: _check_range(k, v) for k, v in dict(raw["ranges"]).items()}
        style_ranges = {
            s: {k: _check_range(k, v) for k, v in dict(r).items()}
            for s, r in dict(raw.get("style_ranges", {})).items()
        }
        probabilities = {k: float(v) for k, v in dict(raw["style_probabilities"]).items()}
        return PopulationSpec(
            ranges=ranges,
            style_probabilities=probabilities,
            style_ranges=style_ranges,
            calibration=dict(raw.get("calibration", {})),
            source=str(path),
        )
    except (OSError, KeyError, TypeError, ValueError) as exc:
        detail = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise ValueError(f"bad population file {path}: {detail}") from exc


def save_population_spec(spec: PopulationSpec, path: str | Path) -> Path:
    """Write ``spec`` as a ranges file, atomically (a crash never leaves half a file)."""
    return write_json_atomic(path, spec.to_json())


def default_population_spec() -> PopulationSpec:
    """The shipped ``assets/population.json``, or the built-in spec if it is not installed."""
    from pvf_gym.paths import asset_path

    try:
        path = asset_path(POPULATION_FILE)
    except FileNotFoundError:
        return builtin_spec()
    return load_population_spec(path)


@lru_cache(maxsize=1)
def _cupboard_goals() -> FloatArray:
    """The default cupboard's goals, (G, 3): what a mind-changer knows of the shelves."""
    from pvf_gym.scene import CupboardScene

    scene = CupboardScene()
    return np.array([scene.goal_position(t) for t in scene.tasks])


class ScriptedHuman(BoundOperator):
    """A scripted operator with the interface ``reset(seed)`` / ``__call__(obs, info)``.

    Args:
        params: the person (its ``style`` sets the route unless ``route`` is given).
        route: ``"planned"`` (via-points around the side wall) or ``"straight"``
            (a straight line to the goal: the naive user); default from the style.
        first_goal: if given, the person first heads for this goal (the other shelf)
            and changes their mind to the observed goal after ``switch_fraction`` of
            that first plan, plus their reaction delay. A (G, 3) array of candidate
            goals means "the candidate farthest from the observed goal", so one
            mind-changer serves both tasks. A ``"mind_changer"`` style defaults to the
            default cupboard's goals.
        switch_fraction: see ``first_goal``; default ``params.switch_fraction``.
        dt: operator period, s (the env's ``dt``; :meth:`bind` sets the env's own).
        max_force: the env's ``max_force``, N per unit action (:meth:`bind` sets the env's own).
        name: a label for tables.
    """

    def __init__(
        self,
        params: HumanParams | None = None,
        route: str | None = None,
        first_goal: FloatArray | None = None,
        switch_fraction: float | None = None,
        dt: float = ENV_DT,
        max_force: float = MAX_FORCE,
        name: str = "human",
    ) -> None:
        self.params = params if params is not None else HumanParams()
        if route is None:
            route = "straight" if self.params.style == "straight" else "planned"
        if route not in ("planned", "straight"):
            raise ValueError(f"unknown route {route!r}; valid: 'planned', 'straight'")
        fraction = self.params.switch_fraction if switch_fraction is None else switch_fraction
        if not 0.0 < fraction < 1.0:
            raise ValueError(f"switch_fraction={fraction!r} must be in (0, 1)")
        self._goals_from_env = first_goal is None and self.params.style == "mind_changer"
        if self._goals_from_env:
            first_goal = _cupboard_goals()
        self.route = route
        self.first_goal = None if first_goal is None else np.asarray(first_goal, dtype=np.float64)
        self.switch_fraction = float(fraction)
        self.dt = float(dt)
        self.max_force = float(max_force)
        self.name = name
        self.reset()

    def __repr__(self) -> str:
        return f"ScriptedHuman(name={self.name!r}, route={self.route!r}, params={self.params})"

    def on_bind(self, facts: EnvFacts) -> None:
        """Learn the env's ``max_force`` and ``dt`` (the benchmark binds before reset)."""
        self.max_force = facts.max_force
        self.dt = facts.dt
        if self._goals_from_env:
            self.first_goal = np.array([facts.goals[t] for t in facts.tasks], dtype=np.float64)

    @property
    def style(self) -> str:
        """The person's planning style (see :data:`STYLES`)."""
        return self.params.style

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; ``seed`` fixes this episode's plan noise and tremor."""
        self._rng = np.random.default_rng(seed)
        self._t = 0.0
        self._plan: PlannedPath | None = None
        self._switch_time = np.inf
        self._switched = self.first_goal is None
        self._corrections = 0
        self._noise = np.zeros(3)
        direction = self._rng.normal(size=3)
        self._tremor_dir = direction / np.linalg.norm(direction)
        self._tremor_phase = float(self._rng.uniform(0.0, 2.0 * np.pi))
        self._speed_jitter = float(self._rng.uniform(0.9, 1.1))

    def _via_points(
        self, start: FloatArray, goal: FloatArray, route: str, back_out: bool = False
    ) -> FloatArray:
        """The person's own route from ``start`` to ``goal`` (with their variability).

        ``back_out``: a re-plan from where the hand is (a change of mind, a correction)
        that starts deeper than the approach point first backs straight out of the
        cupboard, as a person would, instead of cutting through a shelf.
        """
        p = self.params
        aim = goal + self._rng.normal(0.0, p.endpoint_precision, 3)
        if route == "straight":
            return np.array([start, aim])
        approach = goal + APPROACH_OFFSET + self._rng.normal(0.0, p.precision, 3)
        approach[2] = aim[2]
        points = [start]
        if back_out and start[0] > approach[0] + BACK_OUT_MARGIN:
            points.append(np.array([approach[0], start[1], start[2]]))
            start = points[-1]
        mid = start + 0.5 * (approach - start) + p.detour * BULGE_DIRECTION
        mid[2] += p.lift
        mid += self._rng.normal(0.0, p.precision, 3)
        return np.array([*points, mid, approach, aim])

    def _new_plan(
        self,
        start: FloatArray,
        goal: FloatArray,
        start_time: float,
        route: str | None = None,
        back_out: bool = False,
    ) -> PlannedPath:
        """A plan from ``start`` to ``goal`` in the person's style (see :meth:`_via_points`)."""
        via = self._via_points(start, goal, self.route if route is None else route, back_out)
        speed = self.params.speed * self._speed_jitter
        length = float(np.sum(np.linalg.norm(np.diff(via, axis=0), axis=1)))
        if self.params.style != "stop_and_go":
            return PlannedPath(via, max(length / speed, 0.3), start_time)
        n = int(self._rng.integers(STROKES[0], STROKES[1] + 1))
        edges = np.linspace(0.0, 1.0, n + 1)
        breaks = edges[1:-1] + self._rng.uniform(-0.25, 0.25, n - 1) / n
        spans = np.diff(np.r_[0.0, breaks, 1.0])
        strokes = np.maximum(spans * length / speed, 0.2)
        pauses = self.params.pause * self._rng.uniform(0.5, 1.5, n - 1)
        return SubMovementPath(via, breaks, strokes, pauses, start_time)

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        p = self.params
        x = obs[OBS_WRIST].astype(np.float64)
        xd = obs[OBS_VELOCITY].astype(np.float64)
        goal = obs[OBS_GOAL].astype(np.float64)
        if self._plan is None:
            target = goal if self.first_goal is None else self._first_target(goal)
            self._plan = self._new_plan(x, target, start_time=p.reaction_delay)
            if self.first_goal is not None:
                plan = self._plan
                self._switch_time = plan.start_time + self.switch_fraction * plan.duration
        if not self._switched and self._t >= self._switch_time + p.reaction_delay:
            here, _ = self._plan.at(self._t)
            self._plan = self._new_plan(here, goal, start_time=self._t, back_out=True)
            self._switched = True
        if self._should_correct(x, xd, goal):
            near = float(np.linalg.norm(goal - x)) < NEAR_GOAL
            route = "straight" if near else "planned"
            self._plan = self._new_plan(x, goal, start_time=self._t, route=route, back_out=True)
            self._corrections += 1

        x_des, v_des = self._plan.at(self._t)
        force = p.stiffness * (x_des - x) + p.damping * (v_des - xd)
        force += self._signal_noise(force) + self._tremor() + self._motor_noise()
        norm = float(np.linalg.norm(force))
        if norm > p.force_limit:
            force *= p.force_limit / norm
        self._t += self.dt
        return np.clip(force / self.max_force, -1.0, 1.0).astype(np.float32)

    def _should_correct(self, x: FloatArray, xd: FloatArray, goal: FloatArray) -> bool:
        """Whether the hand rests away from the goal after the plan: then reach again.

        A person sees that the object did not arrive (a straight reach stuck on the side
        wall, a plan aimed off) and, one reaction delay after their plan ended and once
        the hand has nearly stopped, makes a corrective reach from where the hand is:
        straight in if it is already at the compartment, around the wall otherwise.
        """
        assert self._plan is not None
        return (
            self._switched
            and self._corrections < MAX_CORRECTIONS
            and self._t >= self._plan.end_time + self.params.reaction_delay
            and float(np.linalg.norm(goal - x)) > CORRECTION_DISTANCE
            and float(np.linalg.norm(xd)) < RESTING_SPEED
        )

    def _first_target(self, goal: FloatArray) -> FloatArray:
        """The goal the person heads for first (see ``first_goal``)."""
        assert self.first_goal is not None
        if self.first_goal.ndim == 1:
            return self.first_goal
        far = np.argmax(np.linalg.norm(self.first_goal - goal, axis=1))
        return self.first_goal[int(far)]

    def _signal_noise(self, command: FloatArray) -> FloatArray:
        """Isotropic noise of total s.d. ``signal_noise`` × ‖command‖ (Harris & Wolpert 1998)."""
        sd = self.params.signal_noise * float(np.linalg.norm(command)) / np.sqrt(3.0)
        return self._rng.normal(0.0, 1.0, 3) * sd

    def _tremor(self) -> FloatArray:
        p = self.params
        phase = 2.0 * np.pi * p.tremor_frequency * self._t + self._tremor_phase
        return p.tremor_amplitude * np.sin(phase) * self._tremor_dir

    def _motor_noise(self) -> FloatArray:
        """Ornstein-Uhlenbeck noise with std ``motor_noise`` and correlation time 0.2 s."""
        a = np.exp(-self.dt / MOTOR_NOISE_TIME_CONSTANT)
        sigma = self.params.motor_noise * np.sqrt(1.0 - a * a)
        self._noise = a * self._noise + self._rng.normal(0.0, sigma, 3)
        return self._noise


def draw_params(rng: np.random.Generator, spec: PopulationSpec | None = None) -> HumanParams:
    """One person: a style by its share, then each parameter uniformly from its range.

    Styles are taken in :data:`STYLES` order, not the file's, so a spec drawn before and
    after a save (which sorts keys) gives the same people.
    """
    spec = builtin_spec() if spec is None else spec
    styles = [s for s in STYLES if s in spec.style_probabilities]
    weights = np.array([spec.style_probabilities[s] for s in styles])
    style = styles[int(rng.choice(len(styles), p=weights / weights.sum()))]
    values = {k: float(rng.uniform(*spec.range_of(style, k))) for k in NUMERIC_FIELDS}
    return HumanParams(style=style, **values)


def draw_population(n: int, seed: int, spec: PopulationSpec) -> list[ScriptedHuman]:
    """``n`` users drawn from ``spec``, reproducible from ``seed`` (the calibration's hook)."""
    if n < 1:
        raise ValueError(f"population size n={n} must be >= 1")
    rng = np.random.default_rng(seed)
    return [ScriptedHuman(draw_params(rng, spec), name=f"user{i}") for i in range(n)]


def make_population(n: int, seed: int = 0) -> list[ScriptedHuman]:
    """``n`` distinct scripted users, reproducible from ``seed``, from the shipped ranges."""
    if n < 1:
        raise ValueError(f"population size n={n} must be >= 1")
    return draw_population(n, seed, default_population_spec())


def make_naive(params: HumanParams | None = None) -> ScriptedHuman:
    """A user who reaches in a straight line at the goal, through the side wall if unguided."""
    return ScriptedHuman(params, route="straight", name="naive")


def make_mind_changer(
    first_goal: FloatArray | None = None,
    params: HumanParams | None = None,
    switch_fraction: float = 0.05,
) -> ScriptedHuman:
    """A user who heads for ``first_goal`` and then switches to the observed goal.

    With ``first_goal=None`` the person knows the env's goals (from :meth:`ScriptedHuman.bind`;
    the default cupboard's before it) and first heads for the one farthest from the
    episode's goal.

    The default switch is decided 5 % into the first plan and acted on after the
    reaction delay, about 0.4 s after the start, while the wrist is still near the
    guides' shared start and both probabilities are in play. A later change of mind is
    not followed in "multi" mode: once one guide's probability is ~1, its 700 N/m spring
    outweighs a person's 20-35 N unless the wrist is pulled across half the gap between
    the rails. Measured with the default person (5 seeds per case): with the shipped
    learned guides, switching at 0.08 of the plan still succeeds for both shelves and at
    0.12 fails; with the wider spline tubes (3 cm) the limit is 0.15-0.20. That is a
    property of the parallel scheme with narrow tubes, reported rather than tuned away.
    """
    from_env = first_goal is None
    operator = ScriptedHuman(
        params,
        first_goal=_cupboard_goals() if from_env else first_goal,
        switch_fraction=switch_fraction,
        name="mind_changer",
    )
    operator._goals_from_env = from_env
    return operator


def population_member(index: int, n: int = 4, seed: int = 0) -> ScriptedHuman:
    """User ``index`` of ``make_population(n, seed)``: a picklable way to name one person.

    Benchmark workers rebuild operators from such import paths and arguments instead of
    receiving live objects.
    """
    if not 0 <= index < n:
        raise ValueError(f"user index {index} out of range for a population of {n}")
    return make_population(n, seed)[index]
