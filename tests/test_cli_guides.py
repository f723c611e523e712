"""``pvf demos record`` and ``pvf guides learn`` end to end, and their input errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pvf_gym.cli import main
from pvf_gym.guides import GuideLibrary, load_demos
from pvf_gym.scene import CupboardScene


def test_record_then_learn_gives_task_named_guides(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    demos_path = tmp_path / "demos.npz"
    assert main(["demos", "record", "--per-task", "3", "--seed", "1", "--out", str(demos_path),
                 "--csv", str(tmp_path / "csv")]) == 0  # fmt: skip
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
    with pytest.raises(SystemExit, match="--per-task must be >= 1"):
        main(["demos", "record", "--per-task", "0", "--out", str(tmp_path / "d.npz")])


def test_shipped_library_is_regenerated_from_the_shipped_demos(tmp_path: Path) -> None:
    from pvf_gym.paths import asset_path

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
