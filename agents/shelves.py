"""The guide maker of the generated scenes (``pvf_gym/Shelves-v0``): people demonstrate, the learner learns.

:func:`people_guides` is what ``pvf_gym.envs.shelves`` finds in the entry-point group
``pvf_gym.scene_guides`` (this distribution's ``pyproject.toml`` names it there), since
``pvf_gym`` may not import ``agents``. As ``scripts/make_scene_guides.py`` does for the
shipped scenes, people of the person model demonstrate every task of the scene in "none"
(:func:`agents.demonstrators.record_demonstrations`, the demonstrators' own seed) and the
project's learner learns one guide per task from the demos labelled with it
(:func:`pvf_gym.guides.learn_library` with ``tasks=``, as ``pvf guides learn --by-task``):
the routes share their way out of the start cell, so clustering them would group the demos
by demonstrator rather than by goal.

The same scene file gives the same bytes: the demonstrators' seed and the learner's seed are
fixed, and the library's creation time is left out of its metadata.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from agents.demonstrators import DEMONSTRATOR_SEED, record_demonstrations
from agents.teacher import DemonstrationError
from pvf_gym.guides import learn_library, save_demos
from pvf_gym.scene.generate import SceneError

LEARNER_SEED = 0
"""EM's seed (``pvf guides learn --seed``'s default)."""
PROBE_DEMOS = 2
"""Demos per task, one person each, recorded first and thrown away: a task nobody can show
fails after 5 x 2 attempts instead of 5 x ``demos_per_task`` (about 4 s against 16 s per
rejected layout here), and the family draws its next layout sooner."""


def people_guides(xml_file: Path, folder: Path, demos_per_task: int) -> dict[str, Any]:
    """Record ``demos_per_task`` people demos of each task of ``xml_file``, learn one guide each.

    Writes ``folder/demos.npz`` and ``folder/guides.npz``; returns who demonstrated and how
    many demos each guide has (a :class:`pvf_gym.envs.shelves.GuideMaker`). A scene whose
    demonstrators fail one task too often is a SceneError, so the family draws another.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        record_demonstrations(per_task=PROBE_DEMOS, seed=DEMONSTRATOR_SEED, xml_file=xml_file,
                              per_person=1)  # fmt: skip
        demos = record_demonstrations(per_task=demos_per_task, seed=DEMONSTRATOR_SEED,
                                      xml_file=xml_file)  # fmt: skip
    except DemonstrationError as exc:  # no scene for people
        raise SceneError(f"{xml_file.name}: {exc}") from exc
    save_demos(folder / "demos.npz", demos.trajectories, demos.dt, tasks=demos.tasks,
               meta=demos.meta)  # fmt: skip
    library, _ = learn_library(demos.trajectories, seed=LEARNER_SEED, tasks=demos.tasks)
    library.metadata["created"].pop("utc", None)  # the same scene, the same bytes
    library.metadata["source"] = "demos.npz"
    library.save(folder / "guides.npz")
    return {
        "maker": "agents.shelves.people_guides", "demonstrator_seed": DEMONSTRATOR_SEED,
        "learner_seed": LEARNER_SEED, "demos": len(demos),
        "demonstrators": sorted(set(demos.meta["demonstrators"])), "guides": list(library.names),
    }  # fmt: skip
