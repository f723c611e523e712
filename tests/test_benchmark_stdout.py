"""What ``pvf benchmark`` prints: the main table and where the files are; the statistics in
``table.md`` always and on stdout only with ``--verbose``; one "not estimable" line for a
group whose mixed models all fail for one reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from pvf_gym.benchmark.report import mixed_model_lines
from pvf_gym.cli import main

TINY = ["benchmark", "--operators", "population", "--users", "1", "--episodes", "1",
        "--tasks", "upper", "--modes", "none,multi", "--workers", "1", "--no-progress"]  # fmt: skip


def test_stdout_has_the_main_table_and_verbose_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main([*TINY, "--out", str(out)]) == 0
    brief = capsys.readouterr().out
    table = (out / "table.md").read_text()
    assert "| execution time [s] |" in brief
    assert "## Paired comparisons" in table and "## Paired comparisons" not in brief
    assert "## Mixed models" in table and "Mixed models" not in brief
    assert f"statistics (paired comparisons, mixed models) in {out / 'table.md'}" in brief
    assert len(brief.splitlines()) < len(table.splitlines())
    # The same folder again (nothing left to run) with --verbose prints all of table.md.
    assert main([*TINY, "--out", str(out), "--verbose"]) == 0
    assert table.strip() in capsys.readouterr().out


def _mixed(fits: dict[str, dict[str, dict[str, object]]]) -> dict[str, object]:
    return {"model": "m", "ci": "ci", "tasks": fits}


def test_one_line_when_every_model_fails_for_one_reason() -> None:
    reason = {"estimable": False, "reason": "1 user: no random intercept"}
    fits = {t: {m: reason for m in ("time_s", "success", "effort_Ns")} for t in ("a", "b")}
    lines = mixed_model_lines(_mixed(fits))
    assert lines == ["", "## Mixed models (random intercept per user)", "",
                     "Not estimable for any task or measure: 1 user: no random intercept."]  # fmt: skip


def test_a_task_whose_models_all_fail_alike_is_one_row() -> None:
    bad = {"estimable": False, "reason": "zero variance"}
    other = {"estimable": False, "reason": "did not converge"}
    fits = {"a": {"time_s": bad, "success": bad}, "b": {"time_s": bad, "success": other}}
    rows = [line for line in mixed_model_lines(_mixed(fits)) if line.startswith("| ")]
    assert rows[1:] == [
        "| a | every measure | – | not estimable: zero variance | | |",
        "| b | execution time [s] | – | not estimable: zero variance | | |",
        "| b | success [%] | – | not estimable: did not converge | | |",
    ]
