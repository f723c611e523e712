"""``pvf demos record`` and ``pvf guides learn`` end to end, and their input errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvf_gym.cli import main
from pvf_gym.guides import GuideLibrary, load_demos
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene


def test_record_then_learn_gives_task_named_guides(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    demos_path = tmp_path / "demos.npz"
    assert main(["demos", "record", "--demonstrators", "teacher", "--per-task", "3", "--seed", "1",
                 "--out", str(demos_path), "--csv", str(tmp_path / "csv")]) == 0  # fmt: skip
    demos = load_demos(demos_path)
    assert len(demos) == 6 and sorted(set(demos.tasks)) == ["lower", "upper"]
    assert demos.dt == pytest.approx(0.002)  # logged at the 500 Hz control rate
    assert len(list((tmp_path / "csv").glob("*.csv"))) == 6

    lib_path = tmp_path / "lib.npz"
    assert (
        main(
            ["guides", "learn", str(tmp_path / "csv"), "--out", str(lib_path), "--components", "3"]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "cluster purity against the true tasks: 100 %" in out
    lib = GuideLibrary.load(lib_path)
    assert sorted(lib.names) == ["lower", "upper"]
    scene = CupboardScene()
    ends, _, _ = lib.evaluate(np.ones(2))
    for name, end in zip(lib.names, ends, strict=True):
        assert np.linalg.norm(end - scene.goal_position(name)) < 0.03, name
    assert lib_path.with_suffix(".png").stat().st_size > 10_000


def test_people_demonstrate_by_default_each_person_per_task_as_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The default demonstrators are the shipped demos' people: the same first demos, bit for bit."""
    demos_path = tmp_path / "demos.npz"
    assert main(["demos", "record", "--per-task", "3", "--out", str(demos_path)]) == 0
    assert "(recorded by people)" in capsys.readouterr().out
    demos = load_demos(demos_path)
    assert demos.dt == pytest.approx(0.02)  # the people act at the env's 50 Hz
    assert sorted(demos.tasks) == ["lower"] * 3 + ["upper"] * 3
    who = demos.meta["demonstrators"]
    assert who[:3] == ["demonstrator0", "demonstrator0", "demonstrator1"], who
    shipped = load_demos(asset_path("cupboard_demos.npz"))
    for task in ("lower", "upper"):
        ours = [t for t, k in zip(demos.trajectories, demos.tasks, strict=True) if k == task]
        theirs = [t for t, k in zip(shipped.trajectories, shipped.tasks, strict=True) if k == task]
        for a, b in zip(ours, theirs[:3], strict=True):
            np.testing.assert_array_equal(a, b)


def test_demos_record_rejects_bad_flags_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d.npz"
    assert main(["demos", "record", "--per-person", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--per-person must be >= 1, got 0" in err, err
    assert main(["demos", "record", "--demonstrators", "teacher", "--per-person", "2",
                 "--out", str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--per-person is for --demonstrators people" in err, err
    assert not out.exists()  # nothing written


def test_learn_rejects_bad_input_before_working(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for argv, message in (
        ([str(tmp_path / "missing.npz")], f"{tmp_path / 'missing.npz'} does not exist"),
        ([str(tmp_path), "--clusters", "0"], "--clusters must be >= 1"),
        ([str(tmp_path), "--out", str(tmp_path / "lib.json")], "must end in .npz"),
    ):
        with pytest.raises(SystemExit) as exc:
            main(["guides", "learn", *argv])
        assert exc.value.code == 2  # a user error: one line on stderr, no traceback
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    with pytest.raises(SystemExit) as exc:
        main(["guides", "learn", str(tmp_path), "--units", "inch"])
    assert exc.value.code == 2 and "invalid choice: 'inch'" in capsys.readouterr().err
    assert main(["demos", "record", "--per-task", "0", "--out", str(tmp_path / "d.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--per-task must be >= 1, got 0" in err, err


def test_shipped_library_is_regenerated_from_the_shipped_demos(tmp_path: Path) -> None:

    out = tmp_path / "again.npz"
    assert main(["guides", "learn", str(asset_path("cupboard_demos.npz")), "--out", str(out)]) == 0
    shipped, again = GuideLibrary.load(asset_path("cupboard_guides.npz")), GuideLibrary.load(out)
    assert shipped.names == again.names
    # Equal to rounding, not bit for bit: EM's sums depend on the installed numpy/BLAS build
    # (a fresh install here on 2026-12-17 gave means 7e-15 m off the shipped file). A real
    # change of the pipeline moves them by far more than 1e-9.
    for a, b in zip(shipped.gmms, again.gmms, strict=True):
        np.testing.assert_allclose(a.means, b.means, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.covariances, b.covariances, rtol=1e-7, atol=1e-15)
        np.testing.assert_allclose(a.priors, b.priors, rtol=0, atol=1e-9)
