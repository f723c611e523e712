"""People demonstrate as in the paper: kinesthetic teaching in "none", each demo labelled.

Demonstrator j of a recording is the person ``make_person(seed=[seed, j])`` of the model the
benchmark's users come from; a demo is kept only if it placed the object without a
collision, so it ends within the env's success tolerance of its task's goal.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.demonstrators import record_demonstrations
from pvf_gym.guides import GuideLibrary, learn_library


@pytest.fixture(scope="module")
def demos():  # type: ignore[no-untyped-def]
    return record_demonstrations(per_task=2, seed=3, per_person=1)


def test_each_demo_is_a_labelled_clean_placement_at_the_operator_rate(demos) -> None:  # type: ignore[no-untyped-def]
    env = gym.make(pvf_gym.ENV_ID)
    tolerance = env.unwrapped.config.limits.success_tolerance
    assert demos.tasks == ["upper", "upper", "lower", "lower"]
    assert demos.dt == pytest.approx(env.unwrapped.dt)  # 50 Hz, the rate people act at
    assert demos.meta["demonstrators"] == ["demonstrator0", "demonstrator1"] * 2
    assert demos.meta["assistance"] == "none"
    for task, x in zip(demos.tasks, demos.trajectories, strict=True):
        # success tests the object's place; the wrist holds it at an offset, to a few mm
        assert np.linalg.norm(x[-1] - env.unwrapped.task_goal(task)) <= tolerance + 0.005
        assert np.linalg.norm(x[0] - env.unwrapped.task_goal(task)) > 0.2
    env.close()


def test_a_recording_is_fixed_by_its_seed(demos) -> None:  # type: ignore[no-untyped-def]
    again = record_demonstrations(per_task=2, seed=3, per_person=1, tasks=("upper",))
    for a, b in zip(again.trajectories, demos.trajectories[:2], strict=True):
        np.testing.assert_array_equal(a, b)
    other = record_demonstrations(per_task=1, seed=4, per_person=1, tasks=("upper",))
    assert other.trajectories[0].shape != demos.trajectories[0].shape or not np.array_equal(
        other.trajectories[0], demos.trajectories[0]
    )


def test_guides_learned_by_task_end_near_their_goals(demos, tmp_path) -> None:  # type: ignore[no-untyped-def]
    lib, _ = learn_library(demos.trajectories, n_components=2, tasks=demos.tasks)
    lib.save(tmp_path / "people.npz")
    env = gym.make(pvf_gym.ENV_ID, guides=str(tmp_path / "people.npz"))
    assert env.unwrapped.guide_names == ["upper", "lower"]
    for name, rail in zip(env.unwrapped.guide_names, env.unwrapped.rails, strict=True):
        assert np.linalg.norm(rail[-1] - env.unwrapped.task_goal(name)) < 0.06, name
    env.close()
    assert isinstance(GuideLibrary.load(tmp_path / "people.npz"), GuideLibrary)


def test_the_demonstrators_are_drawn_from_the_ranges_given() -> None:
    """A calibration that moves the users' ranges re-teaches the guides with them."""
    narrow = {"route_bow": (0.11, 0.12), "speed": (0.5, 0.51)}
    demos = record_demonstrations(per_task=1, seed=3, per_person=1, tasks=("upper",),
                                  ranges=narrow)  # fmt: skip
    shipped = record_demonstrations(per_task=1, seed=3, per_person=1, tasks=("upper",))
    fast, usual = demos.trajectories[0], shipped.trajectories[0]
    # about twice the shipped speed, slowed where the comfort force cannot move the load
    # that fast (agents.person.affordable_plan): the route in fewer samples
    assert len(fast) < 0.85 * len(usual)


def test_task_guides_are_the_shipped_library_of_the_shipped_demos() -> None:
    """``task_guides`` learns what ``pvf guides learn --by-task`` wrote into ``assets/``."""
    from agents.demonstrators import task_guides
    from pvf_gym.guides import load_demos
    from pvf_gym.paths import asset_path

    library = task_guides(load_demos(asset_path("cupboard_demos.npz")))
    shipped = GuideLibrary.load(asset_path("cupboard_guides.npz"))
    assert library.names == shipped.names == ["upper", "lower"]
    for a, b in zip(library.gmms, shipped.gmms, strict=True):
        np.testing.assert_allclose(a.means, b.means, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.covariances, b.covariances, rtol=1e-7, atol=1e-15)
