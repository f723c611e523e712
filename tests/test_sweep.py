"""``pvf sweep``: a grid of benchmark runs, each point the benchmark's own bytes, resumable."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pvf_gym.benchmark.sweep import grid_points, parameter_summaries, point_folder
from pvf_gym.cli import main

# With the task's guide alone ("single") a stiffer guide must hold the wrist closer. (In
# "multi" the default population's user0, guided and so faster, is held by the wider lower
# guide on the way up at k = 1500: the sweep is checked where the physics has one answer.)
COMMON = ["--operators", "population", "--users", "1", "--episodes", "1", "--modes", "none,single",
          "--workers", "1", "--no-progress"]  # fmt: skip
SWEEP = ["sweep", "--param", "k=300,1500", "--param", "energy_tank=false,true", *COMMON]


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 2 × 2 sweep (shared: each test reads it or copies it)."""
    out = tmp_path_factory.mktemp("sweep")
    assert main([*SWEEP, "--out", str(out)]) == 0
    return out


def test_the_grid_is_every_combination_first_parameter_slowest() -> None:
    points = grid_points({"k": [300, 1500], "energy_tank": [False, True]})
    assert points == [{"k": 300, "energy_tank": False}, {"k": 300, "energy_tank": True},
                      {"k": 1500, "energy_tank": False}, {"k": 1500, "energy_tank": True}]  # fmt: skip
    assert point_folder(2, points[2]) == "002_k=1500,energy_tank=false"
    assert point_folder(0, {"guides": "my libs/a.npz"}) == "000_guides=my-libs-a.npz"


def test_a_point_is_the_benchmark_run_with_those_env_kwargs(swept: Path, tmp_path: Path) -> None:
    bench = tmp_path / "bench"
    assert main(["benchmark", *COMMON, "--env-kwarg", "k=1500", "--env-kwarg", "energy_tank=false",
                 "--out", str(bench)]) == 0  # fmt: skip
    point = swept / "points" / "002_k=1500,energy_tank=false"
    assert (point / "episodes.csv").read_bytes() == (bench / "episodes.csv").read_bytes()
    assert json.loads((point / "design.json").read_text())["env_kwargs"] == {
        "k": 1500, "energy_tank": False,
    }  # fmt: skip


def test_one_table_row_per_point_and_mode_and_one_figure_per_parameter(swept: Path) -> None:
    with open(swept / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["k"], r["energy_tank"], r["mode"]) for r in rows] == [
        (k, tank, mode) for k in ("300", "1500") for tank in ("false", "true")
        for mode in ("none", "single")
    ]  # fmt: skip
    assert all(r["n"] == "2" for r in rows), "1 user × 2 tasks × 1 episode per point and mode"
    by_k = {(r["k"], r["mode"]): float(r["tracking_error_cm_mean"]) for r in rows}
    assert by_k[("1500", "single")] < by_k[("300", "single")], "stiffer guides hold the wrist closer"
    assert by_k[("1500", "none")] == by_k[("300", "none")], "k does nothing without guides"
    assert "| k | energy_tank | mode | n |" in (swept / "sweep.md").read_text()
    for key in ("k", "energy_tank"):
        assert (swept / f"sweep_{key}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (swept / "points" / "000_k=300,energy_tank=false" / "figure.png").is_file()


def test_each_parameter_value_pools_the_points_that_have_it(swept: Path) -> None:
    record = json.loads((swept / "sweep.json").read_text())
    with open(swept / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for key, column in (("k", "k"), ("energy_tank", "energy_tank")):
        pooled = parameter_summaries(swept, record, key)
        for value, summary in zip(["300", "1500"] if key == "k" else ["false", "true"], pooled,
                                  strict=True):  # fmt: skip
            sel = [float(r["effort_Ns_mean"]) for r in rows
                   if r[column] == value and r["mode"] == "single"]  # fmt: skip
            assert summary["single"]["effort_Ns"]["n"] == 4, "2 points × 2 episodes"
            assert summary["single"]["effort_Ns"]["mean"] == pytest.approx(np.mean(sel))


def test_a_sweep_resumes_and_ends_with_the_same_bytes(swept: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "resumed"
    shutil.copytree(swept, out)
    path = out / "points" / "001_k=300,energy_tank=true" / "episodes.csv"
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:2]) + lines[2][:10])  # one row kept, one torn
    shutil.rmtree(out / "points" / "003_k=1500,energy_tank=true")
    assert main([*SWEEP, "--out", str(out)]) == 0
    for point in ("001_k=300,energy_tank=true", "003_k=1500,energy_tank=true"):
        rel = Path("points") / point / "episodes.csv"
        assert (out / rel).read_bytes() == (swept / rel).read_bytes()
    assert (out / "sweep.csv").read_bytes() == (swept / "sweep.csv").read_bytes()


def test_resuming_with_another_grid_is_refused(
    swept: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--param", "k=300", *COMMON, "--out", str(swept)])
    assert exc.value.code == 2
    assert "rerun with the same --param and --env-kwarg flags" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("flags", "message"),
    [(["--param", "stiffness=1,2"], "unknown env kwarg 'stiffness'; valid:"),
     (["--param", "k="], "has no values"),
     (["--param", "k=1,1"], "repeats a value"),
     (["--param", "k=1", "--param", "k=2"], "given twice"),
     (["--param", "k=1", "--env-kwarg", "k=2"], "also an --env-kwarg"),
     (["--param", "assistance=none"], "set by the benchmark itself"),
     (["--param", "k=300", "--param", "max_force=-1"], "max_force=-1 must be > 0")],
)  # fmt: skip
def test_bad_params_are_one_line_with_exit_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], message: str
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sweep", *flags, *COMMON, "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not (tmp_path / "run").exists()
