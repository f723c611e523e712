"""``pvf benchmark``: artifacts, resume after kill -9, measures, determinism, bad flags."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pvf_gym.benchmark.episode import EpisodeLog
from pvf_gym.benchmark.measures import COLUMNS, effort, episode_measures, recognition_time
from pvf_gym.benchmark.results import EpisodeFile
from pvf_gym.benchmark.stats import holm, paired_test, rank_biserial
from pvf_gym.cli import main

TINY = ["benchmark", "--operators", "population", "--users", "1", "--episodes", "1", "--modes", "none,multi", "--workers", "1",
        "--no-progress"]  # fmt: skip


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_tiny_run_writes_every_artifact_with_the_exact_columns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main([*TINY, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "1 operator × 2 tasks × 2 modes × 1 episode" in printed  # singular where it is one
    assert "with 1 worker (local, batch 16 (default))" in printed
    with open(out / "episodes.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == COLUMNS
    rows = _rows(out / "episodes.csv")
    assert {(r["task"], r["mode"]) for r in rows} == {
        ("upper", "none"),
        ("upper", "multi"),
        ("lower", "none"),
        ("lower", "multi"),
    }
    assert all(r["recognition_s"] == "" for r in rows if r["mode"] == "none")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["groups"]["upper"]["multi"]["time_s"]["n"] == 1
    assert "collision_rate" in summary["groups"]["lower"]["none"]
    stats = json.loads((out / "stats.json").read_text())
    assert {(c["a"], c["b"]) for c in stats["comparisons"]} <= {("none", "multi")}
    assert "| measure |" in (out / "table.md").read_text()
    assert (out / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_seed_gives_the_same_episodes_csv(tmp_path: Path) -> None:
    for name in ("a", "b"):
        assert main([*TINY, "--episodes", "2", "--out", str(tmp_path / name)]) == 0
    assert (tmp_path / "a" / "episodes.csv").read_bytes() == (
        tmp_path / "b" / "episodes.csv"
    ).read_bytes()
    assert main([*TINY, "--episodes", "2", "--seed", "1", "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "a" / "episodes.csv").read_bytes() != (
        tmp_path / "c" / "episodes.csv"
    ).read_bytes()


def test_resume_after_kill_9_completes_without_duplicates(tmp_path: Path) -> None:
    out = tmp_path / "run"
    csv_path = out / "episodes.csv"
    cmd = [sys.executable, "-c", "import sys; from pvf_gym.cli import main; sys.exit(main(sys.argv[1:]))",
           "benchmark", "--operators", "population", "--users", "1", "--episodes", "8", "--workers", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        if csv_path.exists() and csv_path.read_text().count("\n") >= 6:
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = csv_path.read_bytes()
    complete_before = before[: before.rfind(b"\n") + 1].decode().splitlines()[1:]
    assert 5 <= len(complete_before) < 48, "the kill should land part-way"

    assert main(["benchmark", "--operators", "population", "--users", "1", "--episodes", "8", "--workers", "1", "--no-progress",
                 "--out", str(out)]) == 0  # fmt: skip
    after = csv_path.read_text().splitlines()[1:]
    keys = [tuple(line.split(",")[:4]) for line in after]
    assert len(after) == 48 and len(set(keys)) == 48
    assert set(complete_before) <= set(after), "finished rows must survive unchanged"


def test_torn_last_line_is_cut_on_resume(tmp_path: Path) -> None:
    path = tmp_path / "episodes.csv"
    good = "user0,upper,none,0,1,2.0,1.0,2.0,0,0,10.0,1,,,0.0,0.0,0.0,,\n"
    path.write_text(",".join(COLUMNS) + "\n" + good + "user0,upper,multi,0,1,1.9")
    f = EpisodeFile(path)
    assert f.done() == {("user0", "upper", "none", 0, "")}
    f.close()
    assert path.read_text().endswith(good)


def test_a_file_of_another_kind_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "episodes.csv"
    path.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="not those of a benchmark run"):
        EpisodeFile(path)


def _log(positions_err: list[float], forces: list[list[float]], p_right: list[float]) -> EpisodeLog:
    n = len(positions_err)
    probs = np.column_stack([p_right, 1.0 - np.array(p_right)])
    return EpisodeLog(
        task="upper", dt=0.02, positions=np.zeros((n, 3)), tracking_errors=np.array(positions_err),
        operator_forces=np.array(forces), assistance_forces=np.zeros((n, 3)), probabilities=probs,
        guide_names=["upper", "lower"], lyapunov=np.zeros(n), n_collisions=2, success=True,
        physics_error=False, returns=0.0, weights=probs, object_distances=np.ones(n),
        place_tolerance=0.03,
    )  # fmt: skip


def test_measures_on_a_hand_made_episode() -> None:
    # Reset row (ignored for errors and effort) then 4 steps of 20 ms.
    log = _log(
        [0.5, 0.01, 0.03, 0.02, 0.0],
        [[0, 0, 0], [3, 4, 0], [0, 0, 10], [6, 8, 0], [0, 0, 0]],
        [0.5, 0.95, 0.3, 0.91, 0.99],
    )
    m = episode_measures(log, "multi")
    assert m["time_s"] == pytest.approx(0.08)
    assert m["tracking_error_cm"] == pytest.approx(100 * 0.06 / 4)
    assert m["max_error_cm"] == pytest.approx(3.0)
    # (5 + 10 + 10 + 0) N x 0.02 s
    assert m["effort_Ns"] == pytest.approx(0.5)
    assert effort(np.array([[9.0, 9, 9], [0, 3, 4]]), 0.1) == pytest.approx(0.5)
    # The intended guide holds the larger weight for good from row 3 (t = 0.06 s): row 0 is a
    # tie, and the hold from row 1 is lost at row 2 (0.3 against 0.7).
    assert m["recognition_s"] == pytest.approx(0.06)
    assert m["collided"] and m["n_collisions"] == 2
    assert episode_measures(log, "single")["recognition_s"] is None
    assert recognition_time(np.array([True, True, False]), 0.02) is None
    assert recognition_time(np.array([True, True]), 0.02) == pytest.approx(0.02)


def test_statistics_helpers_against_hand_values() -> None:
    # rank-biserial: |d| ranks 1,2,3 with signs +,+,-: (3 - 3) / 6 = 0
    assert rank_biserial(np.array([1.0, 2.0, -3.0])) == pytest.approx(0.0)
    assert rank_biserial(np.array([1.0, 2.0, 3.0])) == pytest.approx(1.0)
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    # McNemar: 6 pairs go 1 -> 0 and none 0 -> 1: two-sided binomial p = 2 * 0.5**6
    a, b = np.array([1.0] * 6 + [0.0] * 4), np.zeros(10)
    res = paired_test(a, b, binary=True)
    assert res["p_value"] == pytest.approx(2 * 0.5**6) and res["discordant"] == [0, 6]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--modes", "none,turbo"], "unknown --modes \\['turbo'\\]"),
        (["--operators", "no_such_module:make"], "cannot import 'no_such_module'"),
        (["--operators", "agents:no_such_factory"], "has no 'no_such_factory'"),
        (["--episodes", "0"], "--episodes must be >= 1"),
        (["--operators", "robot_9000"], "unknown operator 'robot_9000'"),
    ],
)
def test_bad_flags_fail_before_any_work(
    tmp_path: Path, flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["benchmark", "--out", str(out), *flags])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1
    assert re.search(message, err), err
    assert not out.exists()


def test_an_unknown_task_is_one_line_naming_the_env_tasks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["benchmark", "--out", str(out), "--tasks", "attic"])
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == 2 and not out.exists()
    assert err.count("\n") == 0 and "unknown --tasks ['attic']; valid: upper, lower" in err


def test_a_library_of_three_guides_with_its_own_names_is_benchmarked(tmp_path: Path) -> None:
    # Tasks come from the guides: a, b, c, in guide order, in the design and the outputs.
    start = [0.62, -0.4, 0.36]
    ends = [[0.85, 0.00, 0.53], [0.55, 0.05, 0.30], [0.45, -0.15, 0.60]]  # a: at goal_upper
    doc = {"format_version": 1, "units": "m", "kind": "spline", "guides": [
        {"name": n, "via_points": [start, e], "tube_std": 0.03} for n, e in zip("abc", ends, strict=True)
    ]}  # fmt: skip
    path = tmp_path / "three.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "run"
    flags = [
        "--operators",
        "population",
        "--episodes",
        "1",
        "--users",
        "1",
        "--modes",
        "none,multi",
        "--workers",
        "1",
    ]
    assert (
        main(
            [
                "benchmark",
                *flags,
                "--env-kwarg",
                f"guides={path}",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert json.loads((out / "design.json").read_text())["tasks"] == ["a", "b", "c"]
    assert list(json.loads((out / "summary.json").read_text())["groups"]) == ["a", "b", "c"]
    assert {r["task"] for r in _rows(out / "episodes.csv")} == {"a", "b", "c"}
