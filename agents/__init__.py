"""Synthetic operators for ``pvf_gym/Cupboard-v0``: the agent is the human.

An operator has ``reset(seed=None)`` and ``__call__(obs, info) -> action``, where
``info`` is the dict the env returned with ``obs`` (after ``reset``, its info).

* :func:`make_person`, :func:`make_people`: people (:mod:`agents.person`) who hold a route
  of their own with their arm's impedance, rely on the guide by a reliance r and may change
  their mind; :func:`population_member` is the benchmark's default population of them;
* :func:`make_population`: the older scripted users (:mod:`agents.human`), each with a
  planning style (:data:`STYLES`), drawn from the calibrated ``assets/population.json``
  (:func:`load_population_spec`; :func:`draw_population` draws from any spec);
  :func:`scripted_member` names one of them (``pvf benchmark --operators scripted``);
* :func:`make_naive`, :func:`make_mind_changer`: the two special users;
* :class:`StraightPushOperator`: the simplest push, used by ``pvf demo``;
* :class:`RouteTeacher`: pure pursuit along a task's guide path, the teacher the trained
  operators first imitate (:mod:`agents.pretrain`);
* :func:`load`, :func:`available`: trained policies; ``load("ppo")``/``load("sac")`` act
  across modes under a person's limits (:class:`Limits`, trained in :class:`HumanLimits`).
"""

from agents.human import (
    PARAM_RANGES,
    STYLES,
    HumanParams,
    PopulationSpec,
    ScriptedHuman,
    default_population_spec,
    draw_population,
    load_population_spec,
    make_mind_changer,
    make_naive,
    make_population,
)
from agents.human import population_member as scripted_member
from agents.limits import HumanLimits, Limits
from agents.person import (
    RANGES,
    Person,
    PersonParams,
    make_people,
    make_person,
    population_member,
)
from agents.route import RouteTeacher
from agents.straight import StraightPushOperator
from agents.trained import available, load

__all__ = [
    "available",
    "load",
    "HumanLimits",
    "Limits",
    "RouteTeacher",
    "PARAM_RANGES",
    "STYLES",
    "HumanParams",
    "PopulationSpec",
    "default_population_spec",
    "draw_population",
    "load_population_spec",
    "ScriptedHuman",
    "StraightPushOperator",
    "make_mind_changer",
    "make_naive",
    "make_population",
    "population_member",
    "scripted_member",
    "RANGES",
    "Person",
    "PersonParams",
    "make_people",
    "make_person",
]
