"""``pvf guides learn --by-task``: demos that say their task make one guide per task.

Routes to two goals a few cm apart share most of their way; demonstrators differ more in
their habit (where their route bows) than the goals do at the end. Clustering then groups
the demos by demonstrator; the task labels group them by goal. Every user error is one line
with exit status 2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_learn_own_task import START, learn, user_error, write_csv

from pvf_gym.guides import GuideLibrary, cluster_purity, learn_library, save_demos
from pvf_gym.guides.learn import task_labels

ENDS = {"near": np.array([0.85, 0.20, 0.22]), "far": np.array([0.85, 0.26, 0.22])}
"""Two goals 6 cm apart, side by side as the fork's."""
HABITS = (np.array([0.0, -0.10, 0.10]), np.array([0.0, 0.10, -0.10]))
"""Two demonstrators' bows of the via point, 28 cm apart: far more than the goals."""


def fork_demos() -> tuple[list[np.ndarray], list[str]]:
    """12 demos: each demonstrator shows each goal 3 times (noisy minimum-jerk Béziers)."""
    rng = np.random.default_rng(11)
    demos, tasks = [], []
    for habit in HABITS:
        for task, end in ENDS.items():
            for _ in range(3):
                via = np.array([0.75, 0.0, 0.40]) + habit + rng.normal(0.0, 0.003, 3)
                u = np.linspace(0.0, 1.0, int(rng.integers(120, 160)))
                tau = (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None]
                x = (1 - tau) ** 2 * START + 2 * (1 - tau) * tau * via + tau**2 * end
                demos.append(x + rng.normal(0.0, 5e-4, x.shape))
                tasks.append(task)
    return demos, tasks


def test_task_labels_number_tasks_by_first_appearance() -> None:
    labels, names = task_labels(["b", "a", "b", "c"])
    assert labels.tolist() == [0, 1, 0, 2] and names == ["b", "a", "c"]
    with pytest.raises(ValueError, match="non-empty strings"):
        task_labels(["a", " "])


def test_labels_group_by_goal_where_clustering_groups_by_demonstrator() -> None:
    demos, tasks = fork_demos()
    _, clustered = learn_library(demos, 2, 2)
    assert cluster_purity(clustered, tasks) == 0.5  # one cluster per demonstrator
    lib, labels = learn_library(demos, n_components=2, tasks=tasks)
    assert lib.names == ["near", "far"] and labels.tolist() == [0, 0, 0, 1, 1, 1] * 2
    ends, _, _ = lib.evaluate(np.ones(2))
    for i, name in enumerate(lib.names):
        assert np.linalg.norm(ends[i] - ENDS[name]) < 0.01, (name, ends[i])
    assert lib.metadata["diagnostics"]["cluster_rule"] == "the demos' task labels"
    with pytest.raises(ValueError, match="not both"):
        learn_library(demos, 2, tasks=tasks)
    with pytest.raises(ValueError, match="11 task labels for 12 demos"):
        learn_library(demos, tasks=tasks[:-1])


def test_by_task_on_a_demo_set_and_on_named_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    demos, tasks = fork_demos()
    npz = save_demos(tmp_path / "fork.npz", demos, 0.01, tasks=tasks)
    out = learn([str(npz), "--by-task", "--out", str(tmp_path / "a.npz")], capsys)
    assert "cluster purity against the true tasks: 100 %" in out
    lib = GuideLibrary.load(tmp_path / "a.npz")
    assert lib.names == ["near", "far"]
    assert lib.metadata["naming"]["rule"] == "--by-task"
    folder = tmp_path / "csv"
    folder.mkdir()
    for i, (demo, task) in enumerate(zip(demos, tasks, strict=True)):
        write_csv(folder / f"{task}_{i}.csv", np.arange(len(demo)) * 0.01, demo)
    learn([str(folder), "--by-task", "--out", str(tmp_path / "b.npz")], capsys)
    assert sorted(GuideLibrary.load(tmp_path / "b.npz").names) == ["far", "near"]


def test_by_task_user_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    demos, tasks = fork_demos()
    unlabelled = save_demos(tmp_path / "plain.npz", demos, 0.01)
    labelled = save_demos(tmp_path / "fork.npz", demos, 0.01, tasks=tasks)
    out = str(tmp_path / "lib.npz")
    assert "labels no demo with its task" in user_error(
        [str(unlabelled), "--by-task", "--out", out], capsys
    )
    assert "not both" in user_error(
        [str(labelled), "--by-task", "--clusters", "2", "--out", out], capsys
    )
    assert "not both" in user_error(
        [str(labelled), "--by-task", "--names", "a,b", "--out", out], capsys
    )
    assert not Path(out).exists()
