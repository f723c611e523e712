"""What the commands print: counts in the right number, units, readable stability labels."""

from __future__ import annotations

from pathlib import Path

import pytest

from pvf_gym.cli import main
from pvf_gym.cli.operators import table_lines
from pvf_gym.stability.text import summary_lines
from pvf_gym.text import count


def test_count_puts_the_noun_in_the_right_number() -> None:
    assert [count(n, "operator") for n in (0, 1, 2)] == ["0 operators", "1 operator", "2 operators"]
    assert count(1, "rising step") == "1 rising step"
    assert count(3, "body", "bodies") == "3 bodies" and count(1, "body", "bodies") == "1 body"


def _candidate(rises: int, steps: int, max_dv: float) -> dict:
    return {"lyapunov_violations": rises, "violating_steps": steps, "max_dV": max_dv,
            "rises_without_positive_D": 0, "rises_beyond_D": steps}  # fmt: skip


def test_stability_summary_names_everything_in_words_and_rounds() -> None:
    res = {
        "trials": 1, "storage": "full", "converged": {"upper": 1, "lower": 0, "none": 0},
        "candidates": {"paper": _candidate(1, 2, 0.43128234617596317),
                       "full": _candidate(0, 1, -2.0833e-06)},
        "condition20_fraction": 0.51234, "eq25_agreement": 0.99612,
        "max_integration_residual_ratio": 0.5312, "mean_work": {
            "joint_friction": -0.20860300361195375, "weight_changes": -0.028356800056926992,
            "weight_injection": 0.0},
    }  # fmt: skip
    lines = summary_lines(res, seconds=3.0, workers=1, wall=1.25, frozen=True, tank=False)
    assert lines == [
        "1 trial of 3 s on 1 worker: 1.2 s",
        "where the arm came to rest (final p > 0.99): 1 trial on 'upper', 0 trials on 'lower', "
        "0 trials at no guide",
        "virtual mechanisms fixed (Section V.A), energy tank off; storages checked at every step "
        "(* = the summary's --storage):",
        "   paper: V + T, V of eq. (12): kinetic energy and guide springs",
        "     rose beyond the integration tolerance in 1 of 1 trial: 2 rising steps, 0 without "
        "D > 0, 2 by more than D; largest one-step change +0.43 J",
        " * full: H + T, H = V + the orientation and posture springs' energy",
        "     rose beyond the integration tolerance in 0 of 1 trial: 1 rising step, 0 without "
        "D > 0, 1 by more than D; largest one-step change -2.1e-06 J",
        "condition (20) held on 51.2 % of the informative steps; eq. (25) agreed on 99.6 %",
        "largest integration residual: 0.53 of the tolerance (below 1: the tolerance covers it)",
        "mean work per trial: joint friction -0.209 J, weight changes (D of eq. 14) -0.0284 J, "
        "weight changes that raised the storage (D > 0) 0 J",
    ]
    text = "\n".join(lines)
    for code in ("eq12", "paper_terms", "augmented", "lyapunov_violations", "{"):
        assert code not in text


@pytest.mark.parametrize("sweep", [False, True])
def test_stability_writes_sweeps_png_only_when_a_sweep_is_asked_for(
    sweep: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    flags = ["--kb-sweep", "50", "--sweep-trials", "1"] if sweep else []
    argv = ["stability", "--trials", "1", "--seconds", "0.05", "--workers", "1", "--traces", "1",
            "--out", str(tmp_path), *flags]  # fmt: skip
    assert main(argv) == 0
    written = {p.name for p in tmp_path.iterdir()}
    figures = {"basin.png", "lyapunov.png"} | ({"sweeps.png"} if sweep else set())
    assert written == {"stability.json"} | figures
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"files in {tmp_path}: stability.json, basin.png, lyapunov.png" + (
        ", sweeps.png" if sweep else ""
    )


def test_stability_qvel_beyond_the_speed_limits_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["stability", "--qvel", "2", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "pvf stability: --qvel 2: must be between 0 and 1.31 rad/s, the arm's lowest joint "
        "speed limit"
    ]
    assert not (tmp_path / "x").exists()


def test_operators_table_has_units_and_counts() -> None:
    rows = [
        {"user": "a", "mode": mode, "success": s, "time_s": t, "tracking_error_cm": e,
         "n_collisions": c}
        for mode in ("none", "single", "multi")
        for s, t, e, c in ((True, 2.0, 1.0, 1), (False, 3.0, 2.0, 2))
    ]  # fmt: skip
    lines = table_lines(rows, ["a"], n_tasks=1, episodes=2)
    assert lines[0].split() == ["operator", "mode", "success", "time", "[s]", "error", "[cm]",
                                "collisions", "/", "trial"]  # fmt: skip
    # Means of the two trials: 50 % success, 2.5 s, 1.5 cm, 1.5 collisions per trial.
    assert lines[1].split() == ["a", "none", "50%", "2.50", "1.50", "1.50"]
    assert lines[-1] == "each row: the mean over 1 task × 2 episodes = 2 trials"
