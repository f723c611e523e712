"""``pvf guides import``, ``ends`` and ``check``: GMM files in the authors' format and ours."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from pvf_gym.cli import main
from pvf_gym.guides import GuideLibrary
from pvf_gym.guides.gmm_files import read_graiola
from pvf_gym.scene.goals import read_goals

START = np.array([0.62, -0.40, 0.36])
"""The shipped cupboard's wrist at home: the four guides' common start."""
ENDS = {
    "shelf1": (0.865, -0.2, 0.205),
    "shelf2": (0.865, -0.2, 0.525),
    "shelf3": (0.865, 0.15, 0.205),
    "shelf4": (0.865, 0.15, 0.525),
}
"""Four shelves, two by two, in front of the iiwa (the paper's shelf experiment had four)."""
PHASES = (0.0, 0.5, 1.0)
PRIORS = (0.33334, 0.33333, 0.33334)
"""Rounded to 5 decimals as the authors' files are: they sum to 1.00001."""


def component(start: np.ndarray, end: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """A component at phase ``s`` on the segment start → end, bowed up by 5 cm mid-way.

    Its regression line is the segment's direction, its tube 1 cm wide.
    """
    slope = end - start
    mean = np.concatenate(([s], start + s * slope + [0.0, 0.0, 0.05 * np.sin(np.pi * s)]))
    var_s = 0.02
    cov = np.zeros((4, 4))
    cov[0, 0] = var_s
    cov[0, 1:] = cov[1:, 0] = slope * var_s
    cov[1:, 1:] = np.outer(slope, slope) * var_s + 1e-4 * np.eye(3)
    return mean, cov


def write_graiola(path: Path, end: np.ndarray, scale: float = 1.0) -> None:
    """One guide from START to ``end`` in the authors' text format, positions times ``scale``."""
    lines = [f"{len(PHASES)} 3 0 0"]
    for s, p in zip(PHASES, PRIORS, strict=True):
        mean, cov = component(START, end, s)
        mean[1:] *= scale
        cov[1:, 1:] *= scale**2
        cov[0, 1:] *= scale
        cov[1:, 0] *= scale
        lines += [f"{p} 0 0 0", " ".join(f"{v:.10g}" for v in mean)]
        lines += [" ".join(f"{v:.10g}" for v in row) for row in cov]
    path.write_text("\n".join(lines) + "\n")


def four_files(folder: Path, scale: float = 1.0) -> list[Path]:
    """The four guides' graiola files in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, end in ENDS.items():
        write_graiola(folder / f"{name}.txt", np.array(end), scale)
        paths.append(folder / f"{name}.txt")
    return paths


def gmr_mean_by_hand(
    priors: np.ndarray, means: np.ndarray, covs: np.ndarray, s: float
) -> np.ndarray:
    """GMR's mean at phase ``s``, written out: Σ_k h_k (μ_x,k + Σ_xs,k / σ²_k (s − μ_s,k))."""
    w = np.array(
        [
            p * norm.pdf(s, m[0], np.sqrt(c[0, 0]))
            for p, m, c in zip(priors, means, covs, strict=True)
        ]
    )
    h = w / w.sum()
    lines = [m[1:] + c[1:, 0] / c[0, 0] * (s - m[0]) for m, c in zip(means, covs, strict=True)]
    return np.sum(h[:, None] * np.array(lines), axis=0)


def test_imported_guide_mean_is_the_files_regression(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = four_files(tmp_path / "mm", scale=1000.0)
    out = tmp_path / "lib.npz"
    yaw, shift = 30.0, np.array([0.01, -0.02, 0.03])
    argv = ["guides", "import", *map(str, files), "--format", "graiola", "--units", "mm",
            "--transform", ",".join(map(str, [*shift, yaw])), "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.count("priors summed to 1.00001, renormalised to 1") == 4
    lib = GuideLibrary.load(out)
    assert lib.names == list(ENDS)
    # By hand, from the file's numbers: GMR in millimetres, then metres, then the placement.
    raw = [np.loadtxt(f, skiprows=1).reshape(len(PHASES), 6, 4) for f in files]
    by_hand = [lambda s, r=r: gmr_mean_by_hand(r[:, 0, 0], r[:, 1], r[:, 2:], s) / 1000.0
               for r in raw]  # fmt: skip
    pivot = np.mean([f(0.0) for f in by_hand], axis=0)
    c, s_ = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    for phase in (0.0, 0.13, 0.5, 0.77, 1.0):
        mu, _, _ = lib.evaluate(np.full(4, phase))
        for i, f in enumerate(by_hand):
            expected = rot @ (f(phase) - pivot) + pivot + shift
            np.testing.assert_allclose(mu[i], expected, rtol=0, atol=1e-9)


def test_npz_format_gives_the_same_guide(tmp_path: Path) -> None:
    text = four_files(tmp_path)[0]
    gmm = read_graiola(text).gmm
    npz = tmp_path / "shelf1.npz"
    np.savez(npz, priors=np.array(PRIORS), means=gmm.means, covariances=gmm.covariances)
    for path, fmt in ((text, "graiola"), (npz, "npz")):
        assert main(["guides", "import", str(path), "--format", fmt, "--names", "a",
                     "--out", str(tmp_path / f"{fmt}.npz")]) == 0  # fmt: skip
    a, b = (GuideLibrary.load(tmp_path / f"{f}.npz") for f in ("graiola", "npz"))
    phases = np.linspace(0.0, 1.0, 7)
    for s in phases:
        np.testing.assert_allclose(a.evaluate(np.array([s]))[0], b.evaluate(np.array([s]))[0],
                                   atol=1e-12)  # fmt: skip


def test_ends_writes_the_goals_file_and_check_reads_a_scene(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = tmp_path / "lib.npz"
    assert main(["guides", "import", *map(str, four_files(tmp_path)), "--out", str(lib)]) == 0
    goals = tmp_path / "goals.csv"
    assert main(["guides", "ends", str(lib), "--out", str(goals)]) == 0
    assert goals.read_text().splitlines()[0] == "name,x,y,z"
    read = read_goals(goals)
    ends, _, _ = GuideLibrary.load(lib).evaluate(np.ones(4))
    assert list(read) == list(ENDS)
    np.testing.assert_allclose(np.array(list(read.values())), ends, atol=1e-6)
    capsys.readouterr()
    # On the shipped cupboard none of them ends at a goal: what gym.make refuses.
    assert main(["guides", "check", str(lib)]) == 1
    out = capsys.readouterr().out
    assert "0 of 4 guides end at a goal of cupboard.xml" in out and "refuses" in out


def _bad(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    with pytest.raises(SystemExit) as stop:
        main(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err


def test_bad_gmm_files_are_one_line_naming_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = four_files(tmp_path)[0].read_text().splitlines()
    out = ["--out", str(tmp_path / "x.npz")]
    cases = {
        "priors.txt": ("\n".join([good[0], "0.5 0 0 0", *good[2:]]) + "\n",
                       ["priors.txt", "lines 2, 8, 14", "sum to 1.16667", "within 0.001"]),
        "notpd.txt": ("\n".join([*good[:3], "0.02 0 0 0", *good[4:]]) + "\n",
                      ["notpd.txt", "lines 4-7", "not symmetric"]),
        "neg.txt": ("\n".join([*good[:3], "-0.02 0 0 0", "0 1 0 0", "0 0 1 0", "0 0 0 1",
                               *good[7:]]) + "\n", ["neg.txt", "lines 4-7", "not positive definite"]),
        "word.txt": ("\n".join([*good[:2], "0 0.6 x 0.3", *good[3:]]) + "\n",
                     ["word.txt", "line 3", "component 0's mean", "'0 0.6 x 0.3'"]),
        "dims.txt": ("3 2 0 0\n", ["dims.txt", "line 1", "D = 2", "D = 3"]),
        "short.txt": ("\n".join(good[:10]) + "\n", ["short.txt", "ends after line 10"]),
        "long.txt": ("\n".join([*good, "1 2 3 4"]) + "\n", ["long.txt", "line 20", "K = 3"]),
    }  # fmt: skip
    for name, (text, needles) in cases.items():
        path = _bad(tmp_path, name, text)
        _one_line_exit_2(["guides", "import", str(path), "--format", "graiola", *out], capsys,
                         *needles)  # fmt: skip
        assert not (tmp_path / "x.npz").exists()
    npz = tmp_path / "partial.npz"
    np.savez(npz, priors=np.ones(1))
    _one_line_exit_2(["guides", "import", str(npz), *out], capsys, "partial.npz", "missing arrays")
    first = str(tmp_path / "priors.txt")
    for argv, needle in (
        ([str(tmp_path / "none.txt"), *out], "does not exist"),
        ([first, "--out", str(tmp_path / "x.csv")], "must end in .npz"),
        ([first, "--names", "a,b", *out], "2 names for 1 file"),
        ([first, "--transform", "1,2", *out], "--transform '1,2'"),
    ):
        _one_line_exit_2(["guides", "import", *argv], capsys, needle)


def test_the_cli_formats_are_the_readers() -> None:
    from pvf_gym.cli import guides_import
    from pvf_gym.guides import gmm_files

    assert guides_import.FORMATS == tuple(gmm_files.READERS) == gmm_files.FORMATS
