"""The paper's Fig. 4 values: drawn only on the shipped two-shelf cupboard, at the
calibration's tasks (Task 1 → lower, Task 2 → upper); elsewhere no diamond and no word of
the paper."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from pvf_gym.benchmark.outputs import write_outputs  # noqa: E402
from pvf_gym.benchmark.report import PANELS, PAPER_FIG4, _plot_row, fig4_lines, paper_tasks  # noqa: E402
from pvf_gym.control import ASSISTANCE_MODES  # noqa: E402
from pvf_gym.paths import asset_path  # noqa: E402

SHIPPED = {"Task 1": "lower", "Task 2": "upper"}


@pytest.mark.parametrize(
    ("env_kwargs", "tasks", "expected"),
    [
        ({}, ["upper", "lower"], SHIPPED),
        ({"guides": "learned"}, ["upper", "lower"], SHIPPED),
        ({"guides": "spline", "k": 500.0}, ["lower", "upper"], SHIPPED),
        ({"guides": str(asset_path("cupboard_guides.npz"))}, ["upper", "lower"], SHIPPED),
        ({"xml_file": str(asset_path("cupboard.xml"))}, ["upper", "lower"], SHIPPED),
        ({}, ["upper"], {}),  # one of the two tasks: the pair is not there
        ({"guides": "mine.npz"}, ["upper", "lower"], {}),  # a user's library
        ({"guides": "mine.npz"}, ["high", "left", "low"], {}),
        ({"xml_file": str(asset_path("cupboard_three_shelves.xml"))}, ["upper", "lower"], {}),
        (None, ["upper", "lower"], {}),  # a run whose env is unknown
    ],
)
def test_paper_tasks_only_on_the_shipped_cupboard(
    env_kwargs: dict[str, Any] | None, tasks: list[str], expected: dict[str, str]
) -> None:
    assert paper_tasks(tasks, env_kwargs) == expected


def test_another_env_id_gets_no_paper_values() -> None:
    assert paper_tasks(["upper", "lower"], {}, "pvf_gym/Cupboard-v0") == SHIPPED
    assert paper_tasks(["upper", "lower"], {}, "pvf_gym/Fork-v0") == {}


def _summary(tasks: list[str]) -> dict[str, Any]:
    cell = {"mean": 1.0, "std": 0.1, "n": 2}
    keys = [key for key, _, _ in PANELS]
    return {"groups": {t: {m: dict.fromkeys(keys, cell) for m in ASSISTANCE_MODES} for t in tasks}}


def _diamonds(axes: Any) -> dict[int, list[tuple[float, float]]]:
    """Panel index → the (x, y) of every black diamond drawn in it."""
    found: dict[int, list[tuple[float, float]]] = {}
    for i, ax in enumerate(axes):
        for line in ax.get_lines():
            if line.get_marker() == "D":
                found.setdefault(i, []).extend(zip(line.get_xdata(), line.get_ydata(), strict=True))
    return found


def test_diamonds_sit_at_the_mapped_tasks_with_the_papers_values() -> None:
    tasks = ["upper", "lower"]
    fig, axes = plt.subplots(1, len(PANELS))
    _plot_row(axes, _summary(tasks)["groups"], SHIPPED)
    found = _diamonds(axes)
    assert sorted(found) == [0, 1]  # time and tracking error only
    width = 0.8 / 3
    for panel, key in ((0, "time_s"), (1, "tracking_error_cm")):
        expected = {
            (round(tasks.index(ours) + (j - 1) * width, 9), PAPER_FIG4[key][paper][j])
            for paper, ours in SHIPPED.items() for j in range(3)
        }  # fmt: skip
        assert {(round(x, 9), y) for x, y in found[panel]} == expected
    labels = [t.get_text() for t in axes[0].legend().get_texts()]
    assert "paper: Task 1 at lower, Task 2 at upper" in labels
    plt.close(fig)


@pytest.mark.parametrize("paper", [{}, None])
def test_without_a_mapping_no_diamond_and_no_paper_in_the_legend(paper: Any) -> None:
    fig, axes = plt.subplots(1, len(PANELS))
    _plot_row(axes, _summary(["high", "left", "low"])["groups"], paper or {})
    assert _diamonds(axes) == {}
    labels = [t.get_text() for t in axes[0].legend().get_texts()]
    assert labels and not any("paper" in label.lower() for label in labels)
    plt.close(fig)


def _run_folder(tmp_path: Path, tasks: list[str], env_kwargs: dict[str, Any]) -> Path:
    """A finished run's folder: design.json and episodes.csv with two users."""
    from pvf_gym.benchmark.measures import COLUMNS
    from pvf_gym.benchmark.results import format_row

    out = tmp_path / "run"
    out.mkdir()
    (out / "design.json").write_text(json.dumps({"tasks": tasks, "env_kwargs": env_kwargs}))
    lines = [",".join(COLUMNS) + "\n"]
    for u in ("a", "b"):
        for t in tasks:
            for m in ("none", "multi"):
                row = dict.fromkeys(COLUMNS, 1.0)
                row.update(user=u, task=t, mode=m, episode=0, seed=1, success=True, n_collisions=0,
                           collided=False, recognition_s=None)  # fmt: skip
                lines.append(format_row(row))
    (out / "episodes.csv").write_text("".join(lines))
    return out


@pytest.mark.parametrize(
    ("tasks", "env_kwargs", "drawn"),
    [(["upper", "lower"], {}, True), (["high", "left", "low"], {"guides": "mine.npz"}, False)],
)
def test_write_outputs_reads_the_scene_from_design_json(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tasks: list[str],
    env_kwargs: dict[str, Any], drawn: bool,
) -> None:  # fmt: skip
    from pvf_gym.benchmark import outputs

    seen: list[Any] = []
    monkeypatch.setattr(outputs, "plot_figure", lambda *a, **k: seen.append(a[3]))
    write_outputs(_run_folder(tmp_path, tasks, env_kwargs), 0, "t")
    assert seen == [SHIPPED if drawn else {}]


def test_fig4_cells_beside_the_paper_by_hand() -> None:
    """Every simulated cell 2.0: relative (2 − p) / p per paper value, within when <= 30 %."""
    summary = _summary(["upper", "lower"])
    for task in summary["groups"].values():
        for cells in task.values():
            for key in cells:
                cells[key] = {"mean": 2.0, "std": 0.1, "n": 2}
    lines = fig4_lines(summary, SHIPPED)
    table = [line for line in lines if line.startswith("| Task")]
    assert len(table) == 12
    paper = [v for key in PAPER_FIG4 for values in PAPER_FIG4[key].values() for v in values]
    within = sum(abs(2.0 - p) / p <= 0.30 for p in paper)
    # out: 3.3 s (−39 %), 3.0 cm (−33 %), 5.2 cm (−62 %); the other 9 are within
    assert within == 9 and f"{within} of 12 cells within ±30%" in "\n".join(lines)
    assert "| Task 2 | upper | none | tracking error, mean [cm] | 5.20 | 2.00 | -62% | no |" in table
    assert "| Task 1 | lower | single | execution time [s] | 1.70 | 2.00 | +18% | yes |" in table
    assert fig4_lines(summary, {}) == []


def test_table_md_holds_fig4_only_on_the_papers_scene(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    shipped = write_outputs(_run_folder(tmp_path / "a", ["upper", "lower"], {}), 0, "t")
    assert "## Beside the paper's Fig. 4" in shipped
    mine = write_outputs(_run_folder(tmp_path / "b", ["high", "low"], {"guides": "mine.npz"}), 0, "t")
    assert "Fig. 4" not in mine
