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
* :class:`HumanBody`: a Gymnasium wrapper in which a policy commands a planned hand point
  and the arm of :mod:`agents.person` pushes the wrist, one reaction delay late, rewarded
  by the human cost of :mod:`agents.human_cost` (:class:`HumanCost`), which never reads the
  guides; ``pvf train --modes`` trains in it;
* :class:`RouteTeacher`: pure pursuit along a route planned from the scene, the teacher a
  ``--body limits`` run may first imitate (:mod:`agents.pretrain`);
* :func:`load`, :func:`available`: trained policies; ``load("ppo")``/``load("sac")`` (practised
  in every mode) and ``load("ppo_naive")``/``load("sac_naive")`` (trained in "none" only)
  act through the body they were trained in (:class:`BodyOperator`), on the scenes they
  were trained on.
"""

from agents.body import BodyOperator, HumanBody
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
from agents.human_cost import HumanCost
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
    "BodyOperator",
    "HumanBody",
    "HumanCost",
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
