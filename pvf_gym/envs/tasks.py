"""Tasks come from data: each guide is a task, placed by the scene's sites where they exist.

A task is a name, a goal (the wrist's position at placement), a placement point (the held
object's centre there) and the guide of the same name, which is also its reference path.
The scene may define goals and placement points with ``goal_<name>``/``place_<name>``
sites; a guide whose name matches none is still a task, with its goal at the guide's end
point and its placement point where the object then is (the end point plus the object's
offset from the wrist at the home pose, which the held orientation keeps). So any number
of guides with any names works, on the shipped scene or on a user's own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from pvf_gym.caller import warn_user
from pvf_gym.scene import CupboardScene

FloatArray = NDArray[np.float64]

REACH_MARGIN = 0.05
"""Guide points this far beyond the arm's reach bound are refused (m)."""
GOAL_MATCH_DISTANCE = 0.05
"""A guide ending farther than this from every goal of the scene's tasks is not the scene's (m).

Five times the env's default success tolerance: a guide learned in the scene ends within a
centimetre or two of its goal, and a library from another scene typically tens of centimetres
away (the error this guards against is a forgotten ``xml_file=``).
"""


class GuideNamingWarning(UserWarning):
    """The guides' names match none of the scene's tasks (a library from another scene, or
    named otherwise). Shown once, at the user's call; workers of a benchmark, whose driver
    has shown it already, ignore it."""


@dataclass(frozen=True)
class Task:
    """One task: its name, its guide's index, goal and placement point (m), and their source."""

    name: str
    guide: int
    goal: FloatArray
    place: FloatArray
    from_scene: bool


def resolve_tasks(
    scene: CupboardScene, guide_names: Sequence[str], rails: Sequence[FloatArray]
) -> dict[str, Task]:
    """The tasks of ``guide_names`` (in their order), placed by ``scene``'s sites or the rails.

    ``rails`` are the guides' means sampled from phase 0 to 1. Warns when the scene defines
    tasks and none of them matches a guide: the guides were then probably learned in another
    scene or named otherwise, and their end points, not the scene's goals, serve as goals.
    """
    if scene.tasks and not set(scene.tasks) & set(guide_names):
        warn_user(
            f"guides {list(guide_names)} match none of the tasks {list(scene.tasks)} of "
            f"{scene.xml_path}; their end points serve as goals (name guides after the "
            "scene's goal sites with `pvf guides learn --names`)",
            GuideNamingWarning,
        )
    scene.reset()
    offset = scene.object_position - scene.wrist_position
    tasks: dict[str, Task] = {}
    for i, (name, rail) in enumerate(zip(guide_names, rails, strict=True)):
        if name in scene.tasks:
            tasks[name] = Task(name, i, scene.goal_position(name), scene.place_position(name), True)
        else:
            goal = np.array(rail[-1], dtype=np.float64)
            tasks[name] = Task(name, i, goal, goal + offset, False)
    return tasks


def arm_reach(scene: CupboardScene) -> tuple[FloatArray, float]:
    """(anchor, bound): the first arm joint's position and an upper bound on the wrist's distance.

    The bound is the sum of the body offsets along the chain from the first arm joint's
    body to the wrist site (triangle inequality), so no pose of the arm puts the wrist
    farther from the anchor.
    """
    m = scene.model
    first = int(m.jnt_bodyid[int(m.actuator_trnid[0, 0])])
    body = int(m.site_bodyid[scene.wrist_site_id])
    bound = float(np.linalg.norm(m.site_pos[scene.wrist_site_id]))
    while body != first and body > 0:
        bound += float(np.linalg.norm(m.body_pos[body]))
        body = int(m.body_parentid[body])
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    anchor = (
        data.xpos[first] + data.xmat[first].reshape(3, 3) @ m.jnt_pos[int(m.actuator_trnid[0, 0])]
    )
    return anchor, bound


def check_workspace(
    scene: CupboardScene, guide_names: Sequence[str], rails: Sequence[FloatArray], source: str
) -> None:
    """Refuse guides the arm cannot follow: points beyond its reach (units?) or not finite."""
    anchor, reach = arm_reach(scene)
    for name, rail in zip(guide_names, rails, strict=True):
        if not np.isfinite(rail).all():
            raise ValueError(f"guides {source}: guide {name!r} has non-finite points")
        dist = np.linalg.norm(rail - anchor, axis=1)
        worst = int(np.argmax(dist))
        if dist[worst] > reach + REACH_MARGIN:
            raise ValueError(
                f"guides {source}: guide {name!r} passes {rail[worst].round(3).tolist()}, "
                f"{dist[worst]:.2f} m from the arm's first joint, beyond its reach of "
                f"{reach:.2f} m in {scene.xml_path.name}; positions must be in metres in "
                "the scene's frame (`pvf guides learn --units mm|cm|m` converts demos)"
            )


def nearest_goal(point: FloatArray, goals: Mapping[str, FloatArray]) -> tuple[str, float]:
    """The goal nearest to ``point`` and its distance (m); ``goals`` must not be empty."""
    name = min(goals, key=lambda g: float(np.linalg.norm(goals[g] - point)))
    return name, float(np.linalg.norm(goals[name] - point))


def check_guides_belong(
    scene: CupboardScene, guide_names: Sequence[str], rails: Sequence[FloatArray], source: str
) -> None:
    """Refuse a library none of whose guides ends within :data:`GOAL_MATCH_DISTANCE` of a goal.

    Only a scene that defines tasks is checked (a scene without goal sites takes its goals
    from the guides), and one guide at a goal is enough: a library may add tasks of its own
    beside the scene's (their goals are their end points). A library with no guide at any
    goal is one from another scene, most often a user's guides on the shipped cupboard
    because ``xml_file=`` was not given, which would otherwise only show as a warning to
    rename the guides. The error names the guide that comes nearest.
    """
    if not scene.tasks:
        return
    goals = {t: scene.goal_position(t) for t in scene.tasks}
    misses = [(*nearest_goal(rail[-1], goals), name, rail[-1])
              for name, rail in zip(guide_names, rails, strict=True)]  # fmt: skip
    goal, dist, name, end = min(misses, key=lambda m: m[1])
    if dist > GOAL_MATCH_DISTANCE:
        raise ValueError(
            f"guides {source}: no guide ends within {100 * GOAL_MATCH_DISTANCE:.0f} cm of a "
            f"goal of {scene.xml_path.name}'s tasks; the nearest, guide {name!r}, ends at "
            f"{end.round(3).tolist()}, {100 * dist:.1f} cm from goal_{goal} at "
            f"{goals[goal].round(3).tolist()}: xml_file= may be missing (the scene the "
            "guides were made for)"
        )
