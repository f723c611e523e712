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
  Wolpert, Nature 1998); the reach's force saturates at ``comfort_force`` (20-35 N, what
  people push when guiding a robot). Against a pull that leads away from where they are
  going the arm co-contracts: its stiffness along the pull rises by ``cocontraction``
  (:func:`cocontraction_force`; Burdet et al., Nature 2001), up to the person's
  ``strength`` (50-125 N, half of a maximal one-handed push).
* **An internal model of the load.** On top of the impedance the arm pushes the force that
  moves the robot's apparent mass along the plan, ``internal_model`` × Λ ẍ_plan
  (:func:`internal_model_force`; Shadmehr & Mussa-Ivaldi, J. Neurosci. 1994): people who
  have practised a load move it without the lag and overshoot of a bare impedance.
* **Guidance takes the turns.** A guiding fixture is stiff across its path and compliant
  along it, so in an assisted episode (``info["assistance"]`` other than "none": the
  person is told the condition, as the paper's users knew the mode of a trial) the person
  leaves the force that turns the load to it and pushes only the part of Λ ẍ along their
  motion, and plans the reach for that part (:func:`force_to_give`). Unassisted, the force
  that bends the route around the furniture is theirs, and it is what limits their speed:
  this is why the paper's users were faster with guides.
* **Delay.** Muscle viscoelasticity acts at once; everything voluntary sees the world
  ``delay`` late (visual feedback, 100-200 ms): the start of the reach, yielding to the
  guide, the decision to correct, and acting on a change of mind.
* **Reliance** r (``reliance``, 0-1; the reliance gain of driver models for haptic shared
  control, Abbink, Mulder & Boer, Cogn. Tech. Work 2012): the planned point gives way
  toward where the assistance pulls (the felt force in the observation, times the env's
  ``max_force``), by the fraction r of the way that ends the arm's resistance to the pull
  (:func:`give_target`, :func:`yield_step`): r = 1 follows the guide fully, r = 0 holds the
  plan, and in between the arm holds its plan against the guide with the effective
  stiffness (1 − r) K_h. Nobody gives way to a pull that leads away from their goal
  (:func:`agreement_with`; trust calibrated to what the automation does, Lee & See 2004).
* **Carried elsewhere.** A guided person who sees their hand carried far across their own
  moving plan (:data:`CARRIED_DISTANCE`) toward another of the scene's goals, for one more
  reaction delay, or who rests far from the goal and nearer another one after a reach,
  goes back to where they started and tries again (``Person._carried``,
  ``Person._goes_back``): a guide that holds the wrist on another task's way cannot be
  pushed off it once the ways have parted (k = 700 N/m against the person's force), but
  every guide of the library meets at the start.
* **A change of mind** (``change_of_mind``, the probability per episode): the person first
  intends another of the env's tasks, and at a random time switches to the episode's own,
  re-planning the route from the planned point there.

**Batches.** A person drives n copies of the env at once through :meth:`Person.act_batch`
and :meth:`Person.reset_batch` (the protocol of
:class:`pvf_gym.benchmark.operator.BatchOperator`): one row per copy, all rows the same
person (the same params), each row its own episode. The step is written once, elementwise
over the rows (norms and dot products written out, :func:`norm3`, :func:`dot3`), and
``__call__``/``reset`` are a batch of one row, so row k's actions are bit for bit those
of the same episode driven alone. Each row's episode has its own random streams, spawned
from its seed: one for the planning (route, change of mind), one for the motor noise, drawn
in blocks of :data:`NOISE_BLOCK` steps.

Every setting of the env comes from the env: the operator is bound to it with
:meth:`Person.bind` (the benchmark, the trainers' evaluation and
:func:`pvf_gym.benchmark.operator.check_operator` call it after building the operator and
before the first reset), which reads ``max_force``, ``dt``, the tasks with their goals, and
the scene.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.planning import PlannedPath, PlanStack, StepClock, tabulated_acceleration
from agents.scene_map import SceneMap
from pvf_gym.benchmark.operator import BoundOperator, EnvFacts
from pvf_gym.conventions import OBS_FORCE, OBS_GOAL, OBS_VELOCITY, OBS_WRIST

FloatArray = NDArray[np.float64]
Range = tuple[float, float]

RANGES: dict[str, Range] = {
    "arm_stiffness": (200.0, 1000.0),
    "arm_damping_ratio": (0.2, 1.0),
    "reliance": (0.0, 1.0),
    "speed": (0.05, 1.0),
    "delay": (0.10, 0.20),
    "comfort_force": (10.0, 40.0),
    "strength": (10.0, 150.0),
    "cocontraction": (1.0, 4.0),
    "internal_model": (0.0, 1.0),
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
    "comfort_force": (20.0, 35.0),
    "strength": (50.0, 125.0),
    "cocontraction": (1.0, 3.0),
    "internal_model": (0.7, 1.0),
    "change_of_mind": (0.0, 0.0),
    "route_scatter": (0.005, 0.02),
    "route_bow": (0.0, 0.06),
    "signal_noise": (0.02, 0.10),
}
"""Built-in ranges a parameter left out is drawn from (uniformly), uncalibrated.

K_h, r, the delay, the strength, the co-contraction and the internal model are drawn from
their literature ranges (see :class:`PersonParams`); nobody changes their mind (the paper's
protocol: each user is told the task of the episode, ``pvf benchmark --change-of-mind P``
sets it); the route and speed ranges are what ``scripts/calibrate_population.py`` fits (the
shipped ``assets/population.json`` holds only the
fitted ones, used by :func:`make_people`)."""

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
"""Corrective reaches to the goal a person makes before giving up (a way back to the start,
``Person._goes_back``, is part of the attempt it ends and does not count)."""
CARRIED_DISTANCE = 0.10
"""How far across their own moving plan a guided person's hand must be before they judge
that the guidance carries them elsewhere, m: four times the paper's guided tracking errors
(2.0-2.7 cm, Fig. 4), the deviations a person accepts from a guide that takes them their
way; the default people stay within it in "single" (``tests/test_person_retreat.py``)."""
ROUTE_TRIES = 8
"""Draws of an episode's scattered via points before falling back to the unscattered ones."""
MIN_DURATION = 0.3
"""Shortest planned reach, s."""
AFFORD_ROUNDS = 4
"""Stretches of a plan whose planned force is more than the person gives (:func:`affordable_plan`)."""
NOISE_BLOCK = 256
"""Steps of motor noise a row draws from its noise generator at once (no call per step)."""
BOW_SIZES = np.arange(0.05, 0.6, 0.05)
"""Extra bows searched when the plain bow does not clear the scene, m."""
BOW_DIRECTIONS = 16
"""Directions across the segment searched for each extra bow."""
MIN_VIA_GAP = 1e-3
"""Via points closer than this to the one before them are dropped, m: a spline through a
repeated point has no chord to parameterise it (the approach point of a goal outside any
compartment is the goal itself)."""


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
        comfort_force: the largest force the person puts into their own reach, N (10-40 N;
            drawn from 20-35 N: people guiding a robot's wrist push 10-40 N). Reaching
            minimises effort (Todorov & Jordan, Nat. Neurosci. 2002), so the arm's pull
            along the plan saturates here.
        strength: the largest force the person applies at the hand at all, N (10-150 N;
            drawn from 50-125 N: half of the maximal voluntary one-handed push-pull force,
            about 100-250 N standing, Das & Wang, Int. J. Occup. Saf. Ergon. 2004; an
            effort of seconds at half of it is far inside its endurance, Rohmert 1960).
            Only co-contraction against a pull away from the person's way reaches past
            ``comfort_force`` (:func:`cocontraction_force`); an env whose ``max_force``
            is lower clips the action per axis, as it clips any operator's.
        cocontraction: how many times the arm's stiffness along a pull that leads away
            from the goal rises above K_h (1-4; drawn from 1-3): people co-contract
            selectively along a disturbing direction (Burdet et al., Nature 2001; Kadiallah
            et al., J. Neurophysiol. 2011), and stiffness grows with the force they produce
            (Tee et al., Biol. Cybern. 2004). After practice in an unstable field the
            stiffness along the instability is about two to three times the null field's,
            with little change across it (Burdet et al. 2001; Franklin et al., J. Neurosci.
            2007), so the draw spans 1 (a person who has not adapted) to 3. The paper's
            users practised with the robot before the study.
        internal_model: the fraction of the robot's inertia at the wrist that the person's
            feedforward compensates, 0 (a pure impedance about the plan, which lags and
            overshoots a heavy load) to 1 (a complete internal model) (0-1; drawn from
            0.7-1.0). People moving a novel load learn an internal model of its dynamics
            and push the force that moves it along their plan (Shadmehr & Mussa-Ivaldi, J.
            Neurosci. 1994); after practice it compensates most, rarely all, of the load
            (adaptation indices of about 0.7-0.9 in force channels: Scheidt et al. 2000;
            Smith, Ghazizadeh & Shadmehr, PLoS Biol. 2006). The paper's users practised the
            robot in "none" before the study, as the demonstrators teach in it.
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
    comfort_force: float = 28.0
    strength: float = 80.0
    cocontraction: float = 1.0
    internal_model: float = 0.85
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


def dot3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a·b over the last axis of (..., 3) arrays, written out: elementwise, per row exact.

    (a₀b₀ + a₁b₁) + a₂b₂ in that order, from one product array (few temporaries: it runs
    several times a step).
    """
    ab = np.multiply(a, b)
    return np.asarray(ab[..., 0] + ab[..., 1] + ab[..., 2])


def norm3(v: FloatArray) -> FloatArray:
    """‖v‖ over the last axis of a (..., 3) array, written out (no BLAS reduction)."""
    return np.sqrt(dot3(v, v))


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
    al., Nature 2001), on the current state: it has no voluntary delay. Arrays (..., 3).
    """
    return stiffness * (x_plan - x) + damping * (v_plan - v)


def internal_model_force(
    inertia: FloatArray, fraction: float, plan_acceleration: FloatArray
) -> FloatArray:
    """F_ff = λ Λ̂ ẍ_plan, N, (..., 3): the feedforward of a person's internal model of the load.

    Λ̂ is the robot's apparent mass at the wrist (3, 3), kg
    (:meth:`pvf_gym.scene.CupboardScene.wrist_inertia`), ẍ_plan the planned acceleration
    and λ the person's ``internal_model``. With it the arm moves the load along the plan
    and the impedance only corrects what the model leaves (Shadmehr & Mussa-Ivaldi 1994);
    without it a 1.5 kg arm's impedance drives a 5-10 kg wrist, lags the plan and
    overshoots its end. Written out by columns, Λ₀ a₀ + Λ₁ a₁ + Λ₂ a₂ (Λ_j the j-th
    column), elementwise over the rows like the rest of the step (a BLAS product's bits may
    depend on how many rows it is given).
    """
    a = plan_acceleration
    product = a[..., 0:1] * inertia[:, 0] + a[..., 1:2] * inertia[:, 1] + a[..., 2:3] * inertia[:, 2]
    return fraction * product


def heading(plan_velocity: FloatArray, wrist: FloatArray, goal: FloatArray) -> FloatArray:
    """The unit direction the person means to move in now, (..., 3).

    Where their own plan goes next (the planned velocity's direction): the next stretch of
    the route toward the goal, which may first lead out of a compartment or around a wall;
    the straight direction to the goal while the plan is at rest (before the reach starts
    and after it ends).
    """
    speed = norm3(plan_velocity)
    moving = (speed > RESTING_SPEED)[..., None]
    to_goal = goal - wrist
    direction = np.where(moving, plan_velocity, to_goal)
    return direction / np.maximum(norm3(direction), 1e-9)[..., None]


def agreement_with(felt: FloatArray, direction: FloatArray) -> FloatArray:
    """û·ĥ: how far the felt pull points the way the person means to go, in [-1, 1] (0 with no pull).

    û = F_a / ‖F_a‖ is where the assistance pulls and ĥ the person's :func:`heading`. A
    person judges the guidance by whether it takes them where they want to go (trust
    calibrated to the automation's behaviour, Lee & See, Human Factors 2004); they neither
    read the guides nor know which one pulls. Arrays (..., 3) → (...).
    """
    norm = norm3(felt)
    u = felt / np.maximum(norm, 1e-9)[..., None]
    return dot3(u, direction) * (norm > 1e-9)


def give_target(
    felt: FloatArray, plan: FloatArray, wrist: FloatArray, reliance: float, agreement: FloatArray
) -> FloatArray:
    """Where the planned point goes to give way to the felt force, as an offset from it, m.

    û = F_a / ‖F_a‖ is where the assistance pulls; d = û·(x − x_plan) is how far it has drawn
    the wrist beyond the person's own route that way (both as seen, a delay ago). Giving
    way fully moves the plan by max(d, 0) û, to the wrist along û, so the arm no longer
    resists the pull (and is unchanged across it); a person of reliance r goes the fraction
    r of that: r max(d, 0) û. r = 1 yields fully, r = 0 holds the plan; in between the arm
    holds its plan against the guide with the effective stiffness (1 − r) K_h. After the
    reliance gain of haptic shared control driver models (Abbink, Mulder & Boer 2012).

    A person gives way only to a pull that does not lead away from their goal
    (``agreement`` = :func:`agreement_with` >= 0): guidance that takes them elsewhere loses
    their trust (Lee & See 2004), and people correct the deviations that threaten the task
    goal while leaving the others be (the minimal intervention principle, Todorov & Jordan,
    Nat. Neurosci. 2002). Zero with no felt force. Arrays (..., 3), one give per row.
    """
    norm = norm3(felt)
    u = felt / np.maximum(norm, 1e-9)[..., None]
    along = reliance * np.maximum(dot3(u, wrist - plan), 0.0) * (norm > 1e-9) * (agreement >= 0.0)
    return along[..., None] * u


def cocontraction_force(
    stiffness: float,
    factor: float,
    felt: FloatArray,
    agreement: FloatArray,
    x_plan: FloatArray,
    x: FloatArray,
) -> FloatArray:
    """The extra spring force of an arm that co-contracts against a pull away from its goal, N.

    Along û = F_a / ‖F_a‖, the stiffness rises from K_h to c K_h in proportion to how far
    the pull points away from the goal, a = max(−û·ĝ, 0) (``agreement`` = û·ĝ, seen a delay
    late, as every voluntary act): ΔF = (c − 1) K_h a ((x_plan − x)·û) û. Selective
    co-contraction along a disturbing direction (Burdet et al., Nature 2001; Kadiallah et
    al., J. Neurophysiol. 2011); across the pull and along a helpful one the arm is as
    before. Arrays (..., 3).
    """
    norm = norm3(felt)
    u = felt / np.maximum(norm, 1e-9)[..., None]
    away = np.maximum(-agreement, 0.0)
    return ((factor - 1.0) * stiffness * away * dot3(x_plan - x, u))[..., None] * u


def arm_force(
    p: PersonParams,
    x_plan: FloatArray,
    v_plan: FloatArray,
    x: FloatArray,
    v: FloatArray,
    felt: FloatArray,
    agreement: FloatArray,
    normal: FloatArray,
    feedforward: FloatArray | None = None,
) -> FloatArray:
    """The force the person's arm puts on the wrist, N, (..., 3): the arm of the model.

    The impedance about the planned point (:func:`impedance_force`) plus the internal
    model's ``feedforward`` (:func:`internal_model_force`; None: none), with its
    signal-dependent noise (``normal``: standard normal draws), saturated at the comfort
    force; the co-contraction against a pull away from the person's way
    (:func:`cocontraction_force`, ``agreement`` from :func:`agreement_with`) on top, and the
    whole saturated at the person's strength. One function, so that every body driven by
    these parameters (a scripted person, or a learned policy's body) is the same arm.
    """
    force = impedance_force(p.arm_stiffness, p.arm_damping, x_plan, v_plan, x, v)
    if feedforward is not None:
        force += feedforward
    force += signal_dependent_noise(normal, force, p.signal_noise)
    force = saturate(force, p.comfort_force)
    force += cocontraction_force(p.arm_stiffness, p.cocontraction, felt, agreement, x_plan, x)
    return saturate(force, p.strength)


def yield_step(
    offset: FloatArray, target: FloatArray, dt: float, tau: float = YIELD_TIME
) -> FloatArray:
    """The planned point's offset after one step toward its :func:`give_target`, m.

    δ' = δ + dt/τ (δ* − δ): a first-order approach with the time constant τ of a voluntary
    adaptation, on the delayed observation (the delay is the caller's). Arrays (..., 3).
    """
    return offset + (dt / tau) * (target - offset)


def signal_dependent_noise(normal: FloatArray, force: FloatArray, coefficient: float) -> FloatArray:
    """Isotropic noise of total s.d. ``coefficient`` × ‖force‖, N (Harris & Wolpert 1998).

    ``normal`` holds standard normal draws of the shape of ``force`` (..., 3): the caller's
    generator draws them (in blocks, per row), so one row's noise is its own stream's.
    """
    sd = coefficient * norm3(force) / math.sqrt(3.0)
    return normal * sd[..., None]


def saturate(force: FloatArray, limit: float) -> FloatArray:
    """``force`` scaled down to norm ``limit`` if longer (a person's strength). (..., 3)."""
    return force * (limit / np.maximum(norm3(force), limit))[..., None]


def distinct_points(points: FloatArray, gap: float = MIN_VIA_GAP) -> FloatArray:
    """``points`` without those within ``gap`` of the point kept before them, (P', 3).

    The last point (where the person aims) is always kept: a point it repeats is dropped
    instead. A route of one point is returned as it is (the planner then says so).
    """
    kept = [points[0]]
    for point in points[1:]:
        if float(np.linalg.norm(point - kept[-1])) >= gap:
            kept.append(point)
    if float(np.linalg.norm(points[-1] - kept[-1])) > 0.0:
        if len(kept) > 1 and float(np.linalg.norm(points[-1] - kept[-1])) < gap:
            kept[-1] = points[-1]
        else:
            kept.append(points[-1])
    return np.array(kept)


def minimum_jerk_duration(length: float, speed: float) -> float:
    """Duration of a reach of ``length`` m at mean speed ``speed`` m/s, at least 0.3 s."""
    return max(length / speed, MIN_DURATION)


def force_to_give(
    force: FloatArray, plan_velocity: FloatArray, guided: bool | NDArray[np.bool_]
) -> FloatArray:
    """The part of the internal-model ``force`` (..., 3) the person pushes themselves, N.

    Unguided, all of it. Guided (``guided``, per row), only its component along the planned
    motion ``plan_velocity`` (..., 3): a guiding virtual fixture is compliant along its
    path and stiff across it (the paper, Section II), so its spring supplies the force
    normal to the motion, the one that turns the load, and the person the force along it,
    as a cobot's virtual surfaces bear the constraint forces while its operator supplies
    the motive force (Peshkin, Colgate et al., IEEE Trans. Robot. Autom. 2001). Where the
    plan is at rest (no direction) the force is left whole. Elementwise, per row exact.
    """
    speed = norm3(plan_velocity)
    moving = speed > 1e-9
    along = plan_velocity / np.where(moving, speed, 1.0)[..., None]
    tangential = dot3(force, along)[..., None] * along
    keep = np.asarray(guided, dtype=np.bool_) & moving
    return np.where(keep[..., None], tangential, force)


def peak_feedforward(
    plan: PlannedPath, inertia: FloatArray, fraction: float, dt: float, guided: bool = False
) -> float:
    """The largest internal-model force the person gives along ``plan``, N.

    The plan is sampled at the operator's steps and its acceleration taken as the person's
    plan table takes it (:func:`agents.planning.tabulated_acceleration`); ``guided``: only
    the part left to the person under a guide (:func:`force_to_give`).
    """
    times = plan.start_time + np.arange(0.0, plan.duration + dt, dt)
    _, velocity = plan.at_many(times)
    force = internal_model_force(inertia, fraction, tabulated_acceleration(velocity, dt))
    return float(np.max(norm3(force_to_give(force, velocity, guided))))


def affordable_duration(duration: float, peak_force: float, limit: float) -> float:
    """The reach's duration stretched until its planned force peaks at ``limit``, s.

    Along a fixed path every acceleration of a minimum-jerk reach scales as 1/T², so a
    plan whose internal-model force peaks at F over T peaks at ``limit`` over
    T √(F / limit). People slow down rather than push harder than they will: movement
    vigour falls with the effort a movement costs, heavier loads are moved more slowly
    (Shadmehr, Huang & Ahmed, Curr. Biol. 2016), and the force planned for a reach stays
    within the person's comfort force (:class:`PersonParams`).
    """
    if peak_force <= limit:
        return duration
    return duration * math.sqrt(peak_force / limit)


def affordable_plan(
    via: FloatArray,
    duration: float,
    start_time: float,
    p: PersonParams,
    inertia: FloatArray,
    dt: float,
    guided: bool = False,
) -> PlannedPath:
    """The minimum-jerk plan along ``via``, slowed until its planned force is affordable.

    ``guided``: the force is the part a guide leaves to the person (:func:`force_to_give`).

    :func:`affordable_duration` is exact for a smooth path; the plan's path is a polyline of
    dense samples seen at the operator's steps, so its sampled peak scales only nearly as
    1/T², and the stretch is repeated (at most :data:`AFFORD_ROUNDS` times) until the peak
    of :func:`peak_feedforward` is within 1 % of the comfort force.
    """
    plan = PlannedPath(via, duration, start_time)
    for _ in range(AFFORD_ROUNDS):
        peak = peak_feedforward(plan, inertia, p.internal_model, dt, guided)
        if peak <= 1.01 * p.comfort_force:
            break
        plan = PlannedPath(via, affordable_duration(plan.duration, peak, p.comfort_force), start_time)
    return plan


def draw_params(
    rng: np.random.Generator,
    given: Mapping[str, Any] | None = None,
    ranges: Mapping[str, Range] | None = None,
) -> PersonParams:
    """A person: the ``given`` values (checked), the rest drawn uniformly from ``ranges``.

    Each parameter is drawn by name from a stream of its own (:func:`param_stream`), keyed
    by one root number taken from ``rng``: fixing one parameter leaves the others of the
    same seed unchanged, and adding a parameter to the model changes no existing person.
    """
    given = dict(given or {})
    for name in given:
        if name not in RANGES:
            raise ValueError(f"unknown person parameter {name!r}; valid: {', '.join(RANGES)}")
    draw = {**DRAW_RANGES, **(ranges or {})}
    root = int(rng.integers(2**63))
    values: dict[str, float] = {}
    for name in PARAM_NAMES:
        if name in given:
            values[name] = check_param(name, given[name])
        else:
            values[name] = float(param_stream(root, name).uniform(*draw[name]))
    return PersonParams(**values)


def param_stream(root: int, name: str) -> np.random.Generator:
    """The generator of parameter ``name`` of the person whose root number is ``root``.

    Keyed by the CRC-32 of the name, a fixed function of its text (Python's ``hash`` of a
    str changes from run to run).
    """
    return np.random.default_rng([root, zlib.crc32(name.encode("utf-8"))])


class Person(BoundOperator):
    """A person as an operator: ``bind(env)``, ``reset(seed)``, ``__call__(obs, info)``.

    Also a batch operator (:class:`pvf_gym.benchmark.operator.BatchOperator`):
    ``reset_batch(seeds, mask)``, ``act_batch(obs, infos)``, ``intents``, the same person in
    each of n rows. The single-env methods are a batch of one row, so both paths run the
    one step of :meth:`act_batch`.

    Args:
        params: the person.
        habit: the person's own displacement of their route's mid point, m (3,).
        name: a label for tables.

    Read-only attributes: :attr:`intent` (the task the person means now), :attr:`route` (the
    current plan's via points), :attr:`give` (how far the plan has given way to the guide),
    :attr:`planned_point` (where the arm pulled toward at the last step, after giving way),
    ``params``; :attr:`intents` for a batch.
    """

    def __init__(
        self, params: PersonParams, habit: FloatArray | None = None, name: str = "person"
    ) -> None:
        self.params = params
        self.habit = np.zeros(3) if habit is None else np.asarray(habit, dtype=np.float64)
        self.name = name
        self._bound = False
        self._n = 0
        self.reset()

    def __repr__(self) -> str:
        return f"Person(name={self.name!r}, params={self.params})"

    # ------------------------------------------------------------------ the env's settings
    def on_bind(self, facts: EnvFacts) -> None:
        """Learn the env's ``max_force``, ``dt``, tasks with their goals, and its scene."""
        self.max_force = facts.max_force
        self.dt = facts.dt
        self.tasks = facts.tasks
        self.goals = dict(facts.goals)
        self._goal_table = np.array([self.goals[t] for t in self.tasks], dtype=np.float64)
        self.scene_map = SceneMap.from_scene(facts.scene)
        self.scene_name = str(getattr(facts.scene, "xml_path", "of the env"))
        self.load_inertia = facts.scene.wrist_inertia()
        self.delay_steps = int(round(self.params.delay / self.dt))
        self._clock = StepClock(self.dt)
        self._ring = None
        self._bound = True

    # ------------------------------------------------------------------ what it shows
    @property
    def intents(self) -> list[str | None]:
        """The task each row's person means now (None before the row's first step)."""
        return [None if i < 0 else self.tasks[i] for i in self._intent.tolist()]

    @property
    def intent(self) -> str | None:
        """The task the person means now (after a change of mind, the new one)."""
        self._check_single("intent")
        return self.intents[0]

    @property
    def route(self) -> FloatArray | None:
        """The via points of the current plan, (P, 3) m; None before the first step."""
        self._check_single("route")
        via = self._vias[0]
        return None if via is None else via.copy()

    @property
    def give(self) -> FloatArray:
        """How far the planned point has given way to the guide (:func:`yield_step`), m."""
        self._check_single("give")
        return np.array(self._offset[0])

    @property
    def planned_point(self) -> FloatArray:
        """Where the arm pulled toward at the last step: the plan plus its give, m."""
        self._check_single("planned_point")
        return np.array(self._planned_point[0])

    def _check_single(self, what: str) -> None:
        if self._n != 1:
            raise RuntimeError(
                f"{self.name}: {what} is for one env, but the person drives {self._n} rows; "
                "call reset(seed) to drive one, or read intents for the batch"
            )

    # ------------------------------------------------------------------ episodes
    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; ``seed`` fixes this episode's route, timing and noise.

        One env is a batch of one row: ``reset_batch([seed], [True])``.
        """
        self.reset_batch([seed], np.ones(1, dtype=np.bool_))

    def reset_batch(self, seeds: Sequence[int | None], mask: NDArray[np.bool_]) -> None:
        """Row k starts a new episode with ``seeds[k]`` where ``mask[k]``.

        The batch has ``len(mask)`` rows; a call that resets every row may change it (a new
        batch), any other must keep it. A row's episode draws from its own generators,
        spawned from its seed (``SeedSequence(seed).spawn(2)``: planning, motor noise), so
        it does not depend on the other rows; ``None`` is a fresh nondeterministic seed.
        """
        mask = np.asarray(mask, dtype=np.bool_)
        n = len(mask)
        if len(seeds) != n:
            raise ValueError(f"{len(seeds)} seeds for a mask of {n} rows")
        if n != self._n:
            if not mask.all():
                raise ValueError(
                    f"{self.name}: a batch of {self._n} rows got a mask of {n}; a new batch "
                    "size needs every row reset"
                )
            self._allocate(n)
        for k in np.flatnonzero(mask).tolist():
            self._reset_row(k, seeds[k])

    def _allocate(self, n: int) -> None:
        """Per-row state for a batch of ``n`` rows (each row is reset before use)."""
        self._n = n
        self._steps = np.zeros(n, dtype=np.int64)
        self._started = np.zeros(n, dtype=np.bool_)
        self._all_started = False
        self._intent = np.full(n, -1, dtype=np.int64)
        self._final = np.full(n, -1, dtype=np.int64)
        self._final_goal = np.zeros((n, 3))
        self._intent_goal = np.zeros((n, 3))
        self._origin = np.zeros((n, 3))
        self._retreating = np.zeros(n, dtype=np.bool_)
        self._carried_since = np.full(n, math.inf)
        self._guided = np.zeros(n, dtype=np.bool_)
        self._switch_ready = np.full(n, math.inf)
        self._corrections = np.zeros(n, dtype=np.int64)
        self._offset = np.zeros((n, 3))
        self._planned_point = np.zeros((n, 3))
        self._changes = np.zeros(n, dtype=np.bool_)
        self._switch_fraction = np.zeros(n)
        self._plans = PlanStack(n, self.params.delay)
        self._plan_list: list[PlannedPath | None] = [None] * n
        self._vias: list[FloatArray | None] = [None] * n
        self._plan_rngs: list[np.random.Generator] = [np.random.default_rng(0)] * n
        self._noise_rngs: list[np.random.Generator] = [np.random.default_rng(0)] * n
        self._noise = np.zeros((n, NOISE_BLOCK, 3))
        self._noise_flat = self._noise.reshape(-1, 3)
        self._noise_base = np.arange(n, dtype=np.int64) * NOISE_BLOCK
        self._cursor = self._noise_base.copy()
        self._refill_in = NOISE_BLOCK
        self._ring: FloatArray | None = None

    def _reset_row(self, k: int, seed: int | None) -> None:
        """Row ``k`` forgets its episode and draws the next one's decisions and noise."""
        plan_seed, noise_seed = np.random.SeedSequence(seed).spawn(2)
        rng = np.random.default_rng(plan_seed)
        self._plan_rngs[k] = rng
        self._noise_rngs[k] = np.random.default_rng(noise_seed)
        self._noise[k] = self._noise_rngs[k].standard_normal((NOISE_BLOCK, 3))
        self._cursor[k] = self._noise_base[k]
        self._steps[k] = 0
        self._started[k] = False
        self._all_started = False
        self._intent[k] = -1
        self._final[k] = -1
        self._switch_ready[k] = math.inf
        self._corrections[k] = 0
        self._retreating[k] = False
        self._carried_since[k] = math.inf
        self._offset[k] = 0.0
        self._planned_point[k] = 0.0
        self._plan_list[k] = None
        self._vias[k] = None
        self._changes[k] = bool(rng.uniform() < self.params.change_of_mind)
        self._switch_fraction[k] = float(rng.uniform(*SWITCH_WINDOW))

    def _start(self, k: int, obs: FloatArray, task: str | None, assistance: str | None) -> None:
        """Row ``k``'s first step of an episode: the intent, the first plan, the change of mind.

        ``assistance`` is the episode's mode as the info tells it (None: not told, taken as
        unassisted); any mode but "none" is guided (:func:`force_to_give`).
        """
        self._guided[k] = assistance not in (None, "none")
        goal = obs[OBS_GOAL]
        if task not in self.goals:
            task = min(self.goals, key=lambda t: float(np.linalg.norm(self.goals[t] - goal)))
        assert task is not None
        others = [t for t in self.tasks if t != task]
        rng = self._plan_rngs[k]
        first = str(others[int(rng.integers(len(others)))]) if self._changes[k] and others else task
        self._final[k] = self.tasks.index(task)
        self._final_goal[k] = self.goals[task]
        self._intent[k] = self.tasks.index(first)
        self._intent_goal[k] = self.goals[first]
        self._origin[k] = obs[OBS_WRIST]
        plan = self._new_plan(k, obs[OBS_WRIST], self.goals[first], self.params.delay)
        if first != task:
            switch_time = plan.start_time + self._switch_fraction[k] * plan.duration
            self._switch_ready[k] = switch_time + self.params.delay
        self._started[k] = True

    def via_points(
        self, start: FloatArray, goal: FloatArray, rng: np.random.Generator | None = None
    ) -> FloatArray:
        """The person's route from ``start`` to ``goal`` this episode: (P, 3) wrist positions.

        Out of the compartment (if the object is in one), a bowed mid point, the approach
        point in front of the goal's opening, the aimed goal. Via points scatter by
        ``route_scatter``; a draw that does not clear the scene is redrawn, and after
        :data:`ROUTE_TRIES` the unscattered route is taken. ``rng`` is the episode's planning
        generator (default: the single env's, row 0).
        """
        rng = self._plan_rngs[0] if rng is None else rng
        m = self.scene_map
        p = self.params
        if float(np.linalg.norm(goal - start)) < NEAR_GOAL and m.clear(start, goal):
            return np.array([start, goal + rng.normal(0.0, ENDPOINT_SCATTER, 3)])
        exit_ = m.exit_point(start)
        approach = m.exit_point(goal)
        mid = 0.5 * (exit_ + approach) + self._bow(exit_, approach)
        base = [start] + ([exit_] if np.linalg.norm(exit_ - start) > 1e-6 else []) + [mid, approach]
        fixed = len(base) - 2
        for _ in range(ROUTE_TRIES):
            points = np.array(base)
            points[fixed:] += rng.normal(0.0, p.route_scatter, (2, 3))
            points[fixed] += self.habit
            aim = goal + rng.normal(0.0, ENDPOINT_SCATTER, 3)
            route = np.vstack([points, aim])
            if m.route_clear(route[fixed - 1 : -1]):
                return distinct_points(route)
        return distinct_points(np.vstack([base, goal]))

    def _bow(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """The mid point's bow away from the obstacles, ``route_bow`` long (a habit of caution).

        Away from the obstacles' box centre, level (people carry a load around furniture,
        not over it) and across the segment a→b; if the straight segment a→b does not clear
        the scene, the smallest bow that makes both halves clear is added to it: the sizes
        :data:`BOW_SIZES` in turn, each over :data:`BOW_DIRECTIONS` directions across the
        segment, those nearest ``away`` first (all candidates tested in one call).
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
        v = mid + bow
        if m.clear_many(np.array([a, v]), np.array([v, b])).all():
            return bow
        helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        angles = np.linspace(0.0, 2.0 * np.pi, BOW_DIRECTIONS, endpoint=False)
        directions = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
        directions = directions[np.argsort(-dot3(directions, away), kind="stable")]
        extras = (BOW_SIZES[:, None, None] * directions[None]).reshape(-1, 3)
        vs = v + extras
        ends = np.broadcast_to(a, vs.shape), np.broadcast_to(b, vs.shape)
        clear = m.clear_many(np.vstack([ends[0], vs]), np.vstack([vs, ends[1]]))
        both = np.flatnonzero(clear[: len(vs)] & clear[len(vs) :])
        return bow + extras[both[0]] if len(both) else bow

    def _new_plan(
        self, k: int, start: FloatArray, goal: FloatArray, start_time: float
    ) -> PlannedPath:
        """Row ``k``'s minimum-jerk plan along :meth:`via_points` at the person's speed.

        Slower if that speed would need more force than the person's comfort force to move
        the load (:func:`affordable_plan`; in a guided episode, the force along the way only).
        """
        via = self.via_points(np.asarray(start, dtype=np.float64), goal, self._plan_rngs[k])
        length = float(np.sum(np.linalg.norm(np.diff(via, axis=0), axis=1)))
        p = self.params
        try:
            duration = minimum_jerk_duration(length, p.speed)
            plan = affordable_plan(
                via, duration, start_time, p, self.load_inertia, self.dt, bool(self._guided[k])
            )
        except ValueError as exc:
            name = self.tasks[int(self._intent[k])] if self._intent[k] >= 0 else "its goal"
            raise ValueError(
                f"the person's route to {name!r} at {np.round(goal, 3).tolist()} could not be "
                f"planned in the scene {self.scene_name}: {exc}"
            ) from exc
        self._vias[k] = via
        self._plan_list[k] = plan
        self._plans.set(k, plan, int(self._steps[k]), self._clock)
        return plan

    # ------------------------------------------------------------------ steps
    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The action for one env: :meth:`act_batch` of a batch of one row."""
        self._check_bound()
        self._check_single("__call__")
        infos = {key: np.array([info.get(key)], dtype=object) for key in ("task", "assistance")}
        return self.act_batch(np.asarray(obs)[None], infos)[0]

    def _check_bound(self) -> None:
        if not self._bound:
            raise RuntimeError(
                f"{self.name}: call bind(env) before the first step, so the person knows the "
                "env's max_force, dt, tasks and scene (the benchmark does this itself)"
            )

    def act_batch(self, obs: NDArray[np.float32], infos: dict[str, Any]) -> NDArray[np.float32]:
        """The (n, 3) actions of the n rows for their (n, obs_dim) observations.

        ``infos`` is a vector env's info (``infos["task"][k]`` and ``infos["assistance"][k]``,
        masked by ``infos["_task"]`` and ``infos["_assistance"]`` if present). Each row: the
        voluntary part (start, change of mind, corrections, giving way) on the observation a
        delay ago, the impedance on the current one.
        Elementwise over the rows, so row k's action depends on row k alone.
        """
        self._check_bound()
        now = np.asarray(obs, dtype=np.float64)
        n = self._n
        if now.shape[0] != n:
            raise ValueError(f"{self.name}: {now.shape[0]} observations for a batch of {n} rows")
        p = self.params
        steps = self._steps
        ring = self._ring_for(now.shape[1])
        if not self._all_started:
            for k in np.flatnonzero(~self._started).tolist():
                ring[self._ring_base[k] : self._ring_base[k] + self.delay_steps + 1] = now[k]
                self._slot[k] = self._ring_base[k]
                task, mode = _row_text(infos, "task", k), _row_text(infos, "assistance", k)
                self._start(k, now[k], task, mode)
            self._all_started = True
        ring[self._slot] = now
        self._slot = self._ring_next[self._slot]
        seen = ring[self._slot]
        t = self._clock.at(steps)
        seen_wrist = seen[:, OBS_WRIST]
        switching = t >= self._switch_ready
        correcting = t >= self._plans.ready
        if np.count_nonzero(correcting):
            correcting &= (
                (self._intent == self._final)
                & (self._corrections < MAX_CORRECTIONS)
                & (norm3(self._final_goal - seen_wrist) > CORRECTION_DISTANCE)
                & (norm3(seen[:, OBS_VELOCITY]) < RESTING_SPEED)
            )
        plan = self._plans.at(steps)
        carried = self._carried(plan, seen_wrist, seen[:, OBS_VELOCITY], t)
        if np.count_nonzero(switching) or np.count_nonzero(correcting) or np.count_nonzero(carried):
            self._replan(switching, correcting | carried, seen_wrist, t)
            plan = self._plans.at(steps)
        felt = seen[:, OBS_FORCE] * self.max_force
        agreement = agreement_with(felt, heading(plan[:, 6:9], seen_wrist, self._intent_goal))
        target = give_target(felt, plan[:, 0:3], seen_wrist, p.reliance, agreement)
        self._offset = yield_step(self._offset, target, self.dt)
        self._planned_point = plan[:, 3:6] + self._offset
        feedforward = force_to_give(
            internal_model_force(self.load_inertia, p.internal_model, plan[:, 9:12]),
            plan[:, 6:9],
            self._guided,
        )
        force = arm_force(p, self._planned_point, plan[:, 6:9], now[:, OBS_WRIST],
                          now[:, OBS_VELOCITY], felt, agreement, self._noise_flat[self._cursor],
                          feedforward)  # fmt: skip
        self._steps = steps + 1
        self._cursor += 1
        self._refill_in -= 1
        if self._refill_in <= 0:
            self._refill_noise()
        force /= self.max_force
        return np.minimum(np.maximum(force, -1.0, out=force), 1.0, out=force).astype(np.float32)

    def _ring_for(self, width: int) -> FloatArray:
        """The rows' last ``delay_steps + 1`` observations, (n × depth, width), flat.

        Row k writes its step s to slot ``k * depth + s % depth`` (``_slot``, which steps on
        through ``_ring_next``); a row's first observation fills all of its slots, so the
        slot after the one written at step s holds the observation of step
        max(s − delay_steps, 0): what the row sees a delay late.
        """
        depth = self.delay_steps + 1
        if self._ring is None or self._ring.shape != (self._n * depth, width):
            self._ring = np.zeros((self._n * depth, width))
            self._ring_base = np.arange(self._n, dtype=np.int64) * depth
            slots = np.arange(self._n * depth, dtype=np.int64)
            self._ring_next = slots - slots % depth + (slots % depth + 1) % depth
            self._slot = self._ring_base + self._steps % depth
        return self._ring

    def _refill_noise(self) -> None:
        """A new block of motor noise for the rows that have used theirs up."""
        used = self._cursor - self._noise_base
        for k in np.flatnonzero(used == NOISE_BLOCK).tolist():
            self._noise[k] = self._noise_rngs[k].standard_normal((NOISE_BLOCK, 3))
            self._cursor[k] = self._noise_base[k]
        self._refill_in = NOISE_BLOCK - int((self._cursor - self._noise_base).max())

    def _replan(
        self,
        switching: NDArray[np.bool_],
        correcting: NDArray[np.bool_],
        seen_wrist: FloatArray,
        t: FloatArray,
    ) -> None:
        """New plans toward the episode's goal: after a change of mind, or to correct.

        A change of mind re-plans from the planned point now (the plan plus its give); a
        correction, from the hand as last seen (it rests away from the goal after the plan,
        or the guidance carries it elsewhere, :meth:`_carried`), to the goal or back to the
        start (:meth:`_goes_back`). Both start now (``t``, each row's time) and
        drop the give.
        """
        for k in np.flatnonzero(switching | correcting).tolist():
            now = float(t[k])
            plan = self._plan_list[k]
            assert plan is not None
            if switching[k]:
                here, _ = plan.at(now)
                start = here + self._offset[k]
                self._intent[k] = self._final[k]
                self._intent_goal[k] = self._final_goal[k]
                self._switch_ready[k] = math.inf
            else:
                start = seen_wrist[k]
            back = not switching[k] and self._goes_back(k, start)
            self._corrections[k] += int(not (switching[k] or back))
            self._retreating[k] = back
            self._new_plan(k, start, self._origin[k] if back else self._final_goal[k], now)
            self._offset[k] = 0.0

    def _carried(
        self, plan: FloatArray, seen_wrist: FloatArray, seen_velocity: FloatArray, t: FloatArray
    ) -> NDArray[np.bool_]:
        """The rows whose guidance carries the hand away from the person's way, as seen now.

        A guided person on their way to the episode's goal (no change of mind pending, not
        already going back) sees their hand farther than :data:`CARRIED_DISTANCE` across
        the line their plan moves along (the plan as of the seen observation, a delay ago,
        plus its give), heading for another of the scene's goals
        (:meth:`_toward_another_goal`). Lagging along the way is not being carried
        elsewhere (a guide's damping slows everyone), so only the part across the plan's
        motion counts, and only while the plan moves; nor is a guide that takes its own way
        to the person's goal, wider than their plan around a turn, so the hand must also be
        heading into another goal's place. Every voluntary act sees the world a
        delay late, this one too, and the person acts on what they saw once it has lasted
        one more of their delays (``delay``, 100-200 ms; instructed reactions to a
        perturbation take 70-320 ms, Crago, Houk & Hasan 1976): on scenes whose guides run
        close, another guide often holds the weight for a moment and lets it go.
        """
        velocity = plan[:, 6:9]
        speed = norm3(velocity)
        candidates = self._guided & ~self._retreating & (speed > RESTING_SPEED)
        if not np.count_nonzero(candidates):
            self._carried_since[:] = math.inf
            return candidates
        along = velocity / np.maximum(speed, 1e-9)[..., None]
        meant = plan[:, 0:3] + self._offset
        off = seen_wrist - meant
        across = off - dot3(off, along)[..., None] * along
        elsewhere = candidates & (norm3(across) > CARRIED_DISTANCE) & (self._intent == self._final)
        if np.count_nonzero(elsewhere):
            elsewhere &= self._toward_another_goal(seen_wrist, seen_velocity, self._final)
        self._carried_since = np.where(elsewhere, np.minimum(self._carried_since, t), math.inf)
        return elsewhere & (t - self._carried_since >= self.params.delay)

    def _toward_another_goal(
        self, hand: FloatArray, velocity: FloatArray, final: NDArray[np.int64]
    ) -> NDArray[np.bool_]:
        """Per row, whether the hand (m, 3), moving at ``velocity`` (m, 3), heads for another goal.

        Another of the env's goals is nearer than the row's own (the task index ``final``,
        (m,)) and the hand closes on it at least as fast as on its own (at rest, nearer is
        enough). The person knows the scene's places (the tasks' goals, as they know the
        furniture), not the guides: a load carried toward another shelf's place is going
        elsewhere. False in a scene of one goal.
        """
        gaps = self._goal_table[None, :, :] - hand[:, None, :]
        distance = np.sqrt(np.sum(gaps * gaps, axis=2))
        closing = np.sum(gaps * velocity[:, None, :], axis=2) / np.maximum(distance, 1e-9)
        rows = np.arange(len(hand))
        own, own_closing = distance[rows, final], closing[rows, final]
        distance[rows, final] = np.inf
        nearest = np.argmin(distance, axis=1)
        return (distance[rows, nearest] < own) & (closing[rows, nearest] >= own_closing)

    def _goes_back(self, k: int, hand: FloatArray) -> bool:
        """Whether row ``k``'s next reach from ``hand`` goes back to the start, not to the goal.

        A guided person whose hand is far from the goal (farther than :data:`NEAR_GOAL`)
        after the guidance carried it elsewhere (:meth:`_carried`), or who rests there after
        a reach, goes back to where they started, unless they are there already, and tries
        again from there: the start is where the guidance left them free to choose their
        way. (An assumption of this model, not a measured behaviour: the paper reports no
        user taken to the other shelf, and the benchmark's multi column tests it.)
        Unguided, or near the goal or the start, the reach goes to the goal.
        """
        far_from_goal = float(np.linalg.norm(self._final_goal[k] - hand)) > NEAR_GOAL
        far_from_start = float(np.linalg.norm(self._origin[k] - hand)) > NEAR_GOAL
        still = np.zeros((1, 3))
        elsewhere = bool(self._toward_another_goal(hand[None], still, self._final[k : k + 1])[0])
        return bool(self._guided[k]) and far_from_goal and far_from_start and elsewhere

    def parameters(self) -> dict[str, float]:
        """The person's parameters by name (the ``users.csv`` columns)."""
        return asdict(self.params)


def _row_text(infos: Mapping[str, Any], key: str, k: int) -> str | None:
    """Row ``k``'s ``key`` (a text: the task, the mode) in a vector env's info, or None."""
    values = infos.get(key)
    if values is None:
        return None
    present = infos.get(f"_{key}")
    if present is not None and not bool(present[k]):
        return None
    value = values[k]
    return value if isinstance(value, str) else None


def make_person(
    seed: int | Sequence[int] | np.random.SeedSequence | None = 0,
    env: Any | None = None,
    name: str = "person",
    ranges: Mapping[str, Range] | None = None,
    **params: float,
) -> Person:
    """A person with the given parameters; any left out are drawn from their ranges with ``seed``.

    ``params`` are named as in :class:`PersonParams` (``arm_stiffness``, ``arm_damping_ratio``,
    ``reliance``, ``speed``, ``delay``, ``comfort_force``, ``strength``, ``cocontraction``,
    ``change_of_mind``, ``route_scatter``,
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


def population_member(
    index: int, n: int = 4, seed: int = 0, change_of_mind: float | None = None
) -> Person:
    """Person ``index`` of ``make_people(n, seed)``: the benchmark's ``--operators population``.

    Workers rebuild operators from such import paths and arguments instead of receiving
    live objects. ``change_of_mind`` (``pvf benchmark --change-of-mind P``) replaces the
    drawn probability of a change of mind (0 in the shipped population, as in the paper's
    protocol), and nothing else about the person.
    """
    if not 0 <= index < n:
        raise ValueError(f"user index {index} out of range for a population of {n}")
    person = person_of_seed(np.random.SeedSequence([seed, index]), default_ranges(), f"user{index}")
    if change_of_mind is None:
        return person
    params = replace(person.params, change_of_mind=check_param("change_of_mind", change_of_mind))
    return Person(params, habit=person.habit, name=person.name)
