"""People on a user's scene of open boards: every episode ends, in every mode, without an error.

Open boards have no compartment: each goal is its own approach point, which made the people's
fallback route repeat the goal (scipy: "`x` must be strictly increasing sequence"). The scene
is written by ``pvf_gym.scene.generate.write_scene`` (``pvf scene new --kind boards``), its
guides are straight rails from the start to each goal (``agents.teacher.scene_task_guides``).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import pvf_gym
from agents.person import make_people
from agents.teacher import scene_task_guides
from pvf_gym.benchmark import run_episode
from pvf_gym.scene.generate import write_scene

GOALS = {"left": (0.80, -0.15, 0.45), "right": (0.80, 0.20, 0.30)}
START = (0.55, -0.40, 0.40)


def test_people_finish_every_episode_on_open_boards(tmp_path: Path) -> None:
    xml = tmp_path / "boards.xml"
    write_scene(GOALS, xml, START, kind="boards")
    guides = scene_task_guides(xml)
    people = make_people(2, seed=5)
    for mode in ("none", "single", "multi"):
        env = gym.make(pvf_gym.ENV_ID, assistance=mode, xml_file=str(xml), guides=guides)
        assert set(env.unwrapped.tasks) == set(GOALS)
        for person in people:
            person.bind(env)
            for task in GOALS:
                for episode in range(5):
                    log = run_episode(env, person, seed=100 * episode + 1, task=task)
                    assert len(log.operator_forces) > 0
                    assert np.isfinite(log.positions).all()
        env.close()
