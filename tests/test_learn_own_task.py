"""Bring your own task: ``pvf guides learn`` on a user's CSV demos of three reaches.

What a new user does: log 18 demos of 3 reaches (6 noisy copies each) as ``t,x,y,z``
files, learn guides, name them. Every user error must be one line on stderr naming the
file and the reason, with exit status 2 and no traceback.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from pvf_gym.cli import main
from pvf_gym.guides import GuideLibrary, cluster_purity, save_demos

START = np.array([0.55, -0.35, 0.35])
REACHES = (  # (via point, end point), in the iiwa's workspace (m, robot base frame)
    ((0.75, 0.0, 0.60), (0.85, 0.25, 0.55)),
    ((0.80, -0.10, 0.25), (0.85, 0.20, 0.22)),
    ((0.50, 0.00, 0.50), (0.60, 0.25, 0.40)),
)
DT = 0.01


def reach(rng: np.random.Generator, shape: int) -> tuple[np.ndarray, np.ndarray]:
    """One noisy minimum-jerk demo of reach ``shape`` (quadratic Bezier), 100 Hz."""
    via, end = (np.array(p) for p in REACHES[shape])
    n = int(rng.integers(120, 180))
    u = np.linspace(0.0, 1.0, n)
    tau = (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None]
    x = (1 - tau) ** 2 * START + 2 * (1 - tau) * tau * via + tau**2 * end
    x = x + rng.normal(0.0, 0.003, 3) * np.sin(np.pi * tau) + rng.normal(0.0, 5e-4, x.shape)
    return np.arange(n) * DT, x


def write_csv(path: Path, t: np.ndarray, x: np.ndarray, scale: float = 1.0) -> Path:
    """A ``t,x,y,z`` file; ``scale`` 1000 writes millimetres."""
    rows = [
        ",".join(repr(float(v)) for v in (ti, *(scale * xi))) for ti, xi in zip(t, x, strict=True)
    ]
    path.write_text("\n".join(["t,x,y,z", *rows]) + "\n")
    return path


def three_reaches(folder: Path, scale: float = 1.0) -> list[int]:
    """18 CSV demos, 6 of each reach, in a shuffled order; returns the true reach per file."""
    rng = np.random.default_rng(7)
    truth = [int(k) for k in rng.permutation(np.repeat(np.arange(3), 6))]
    folder.mkdir(parents=True, exist_ok=True)
    for i, shape in enumerate(truth):
        write_csv(folder / f"demo_{i:02d}.csv", *reach(rng, shape), scale=scale)
    return truth


@pytest.fixture(scope="module")
def csv_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[int]]:
    folder = tmp_path_factory.mktemp("reaches") / "csv"
    return folder, three_reaches(folder)


def learn(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``pvf guides learn`` in-process (fast: 3 components, no LOO); return stdout."""
    assert main(["guides", "learn", *argv, "--components", "3"]) == 0
    return capsys.readouterr().out


def user_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``pvf guides learn`` expecting a user error; return its single stderr line."""
    with pytest.raises(SystemExit) as exc:
        main(["guides", "learn", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("pvf guides learn: ") and err.endswith("\n")
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def expected_clusters(truth: list[int]) -> list[int]:
    """Reach of each cluster in cluster order (clusters are numbered by first demo)."""
    return list(dict.fromkeys(truth))


def test_three_reaches_named_with_names(
    csv_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, truth = csv_folder
    out = learn([str(folder), "--names", "a,b,c", "--out", str(tmp_path / "lib.npz")], capsys)
    lib = GuideLibrary.load(tmp_path / "lib.npz")
    assert lib.names == ["a", "b", "c"]
    labels = lib.metadata["diagnostics"]["labels"]
    assert cluster_purity(labels, truth) == 1.0
    ends, _, _ = lib.evaluate(np.ones(3))
    for c, shape in enumerate(expected_clusters(truth)):
        assert np.linalg.norm(ends[c] - REACHES[shape][1]) < 0.02
    assert lib.metadata["naming"] == {"rule": "--names", "per_guide": ["--names"] * 3}
    # Each cluster is listed with its index, its name and its files, so names can be chosen.
    for c, name in enumerate(lib.names):
        files = [f"demo_{i:02d}.csv" for i, lab in enumerate(labels) if lab == c]
        assert f"cluster {c}, guide '{name}': 6 demos" in out
        assert f"    {', '.join(files)}\n" in out
    assert "note:" not in out


def test_three_reaches_without_names_fall_back_with_a_note(
    csv_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = csv_folder
    out = learn([str(folder), "--out", str(tmp_path / "lib.npz")], capsys)
    assert GuideLibrary.load(tmp_path / "lib.npz").names == ["guide_0", "guide_1", "guide_2"]
    notes = [line for line in out.splitlines() if line.startswith("note:")]
    assert len(notes) == 1
    assert "cupboard.xml" in notes[0] and "--names a,b,c" in notes[0]
    assert "from its nearest goal" in notes[0]  # the cupboard's goals are far from these ends


def test_goal_sites_of_another_scene_name_the_guides(
    csv_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, truth = csv_folder
    sites = "".join(
        f'<site name="goal_{task}" pos="{" ".join(map(str, REACHES[k][1]))}"/>'
        for task, k in (("top", 0), ("shelf", 1), ("bin", 2))
    )
    xml = tmp_path / "mine.xml"
    xml.write_text(
        f'<mujoco><worldbody><site name="start" pos="0 0 0"/>{sites}</worldbody></mujoco>'
    )
    out = learn([str(folder), "--xml-file", str(xml), "--out", str(tmp_path / "lib.npz")], capsys)
    by_shape = {0: "top", 1: "shelf", 2: "bin"}
    want = [by_shape[k] for k in expected_clusters(truth)]
    assert GuideLibrary.load(tmp_path / "lib.npz").names == want
    assert "note:" not in out


def test_millimetres_with_units_mm_give_the_same_library(
    csv_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = csv_folder
    mm = tmp_path / "mm"
    assert three_reaches(mm, scale=1000.0) == csv_folder[1]
    err = user_error([str(mm), "--out", str(tmp_path / "x.npz")], capsys)
    assert str(mm / "demo_00.csv") in err
    assert "positions look like millimetres; pass --units mm" in err
    learn([str(folder), "--names", "a,b,c", "--out", str(tmp_path / "m.npz")], capsys)
    learn([str(mm), "--units", "mm", "--names", "a,b,c", "--out", str(tmp_path / "mm.npz")], capsys)
    a, b = GuideLibrary.load(tmp_path / "m.npz"), GuideLibrary.load(tmp_path / "mm.npz")
    assert a.names == b.names and b.metadata["demo_units"] == "mm"
    assert a.metadata["diagnostics"]["labels"] == b.metadata["diagnostics"]["labels"]
    for ga, gb in zip(a.gmms, b.gmms, strict=True):
        np.testing.assert_allclose(ga.means, gb.means, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ga.covariances, gb.covariances, rtol=1e-6, atol=1e-12)


def test_names_must_fit_the_clusters(
    csv_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = csv_folder
    err = user_error([str(folder), "--names", "a,b", "--out", str(tmp_path / "l.npz")], capsys)
    assert "--names: 2 names (a,b) for 3 clusters of 6, 6, 6 demos" in err
    assert not (tmp_path / "l.npz").exists()
    for names, reason in (("a,a,b", "duplicate name 'a'"), ("a,,b", "non-empty"),
                          ("a,b c,d", "without spaces")):  # fmt: skip
        err = user_error([str(folder), "--names", names], capsys)
        assert f"--names {names!r}" in err and reason in err
    err = user_error([str(folder), "--names", "a,b,c", "--keep-names"], capsys)
    assert "--names or --keep-names" in err
    err = user_error([str(folder), "--clusters", "19"], capsys)
    assert f"--clusters 19: {folder} holds only 18 demos" in err


def _demo_rows(n: int = 40) -> list[str]:
    t, x = reach(np.random.default_rng(1), 0)
    return [
        ",".join(repr(float(v)) for v in (ti, *xi)) for ti, xi in zip(t[:n], x[:n], strict=True)
    ]


def _folder_with(tmp_path: Path, name: str, text: str) -> tuple[Path, Path]:
    """A folder with one good demo and one file ``name`` holding ``text``."""
    folder = tmp_path / "demos"
    folder.mkdir()
    write_csv(folder / "a_good.csv", *reach(np.random.default_rng(2), 1))
    bad = folder / name
    bad.write_text(text)
    return folder, bad


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("time,x,y,z\n" + "\n".join(_demo_rows()), "line 1: header must be t,x,y,z"),
        ("t,x,y,z\n" + "\n".join(_demo_rows()[:5] + ["0.05,0.6,nan,0.3"]), "NaN"),
        ("t,x,y,z\n" + "\n".join(_demo_rows(5)), "only 5 samples, need >= 10"),
        ("t,x,y,z\n" + "\n".join(f"{0.01 * i!r},0.6,0.1,0.3" for i in range(50)), "motionless"),
        (
            "t,x,y,z\n" + "\n".join(f"{0.01 * i!r},{3.0 + 0.01 * i!r},0,0.5" for i in range(50)),
            "beyond any arm's reach (2.5 m)",
        ),
        (
            "t,x,y,z\n"
            + "\n".join(f"{0.01 * i!r},{0.5 + 0.3 * (i == 20)!r},0,0.5" for i in range(50)),
            "m/s",
        ),
    ],
    ids=["bad-header", "nan", "too-few-samples", "motionless", "beyond-reach", "jump"],
)
def test_bad_csv_is_one_line_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, reason: str
) -> None:
    folder, bad = _folder_with(tmp_path, "b_bad.csv", text)
    err = user_error([str(folder)], capsys)
    assert str(bad) in err and reason in err


def test_file_errors_are_one_line_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "empty").mkdir()
    err = user_error([str(tmp_path / "empty")], capsys)
    assert str(tmp_path / "empty") in err and "no .csv demo files" in err

    err = user_error([str(tmp_path / "missing.npz")], capsys)
    assert str(tmp_path / "missing.npz") in err and "does not exist" in err

    text = tmp_path / "demos.npz"
    text.write_text("t,x,y,z\n0,1,2,3\n")
    err = user_error([str(text)], capsys)
    assert str(text) in err and "not an .npz demo set (not a zip archive)" in err

    pickled = tmp_path / "pickled.npz"
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with zipfile.ZipFile(pickled, "w") as z:
        z.write(tmp_path / "obj.npy", "lengths.npy")
        for key in ("positions", "dt", "metadata_json"):
            z.write(tmp_path / "obj.npy", f"{key}.npy")
    err = user_error([str(pickled)], capsys)
    assert str(pickled) in err and "not a readable .npz demo set" in err

    from pvf_gym.paths import asset_path

    err = user_error([str(asset_path("cupboard_guides.npz"))], capsys)
    assert "cupboard_guides.npz" in err and "missing arrays" in err

    one = tmp_path / "one.csv"
    write_csv(one, *reach(np.random.default_rng(0), 0))
    err = user_error([str(one)], capsys)
    assert str(one) in err and "folder holding the t,x,y,z CSV files" in err

    binary = tmp_path / "bin"
    binary.mkdir()
    (binary / "x.csv").write_bytes(b"\xff\xfe\x00t,x")
    err = user_error([str(binary)], capsys)
    assert str(binary / "x.csv") in err and "not a UTF-8 text file" in err


def test_npz_errors_name_the_file_and_the_demo(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(0)
    good = [reach(rng, k)[1] for k in (0, 1)]
    path = save_demos(tmp_path / "mm.npz", [1000.0 * d for d in good], dt=DT)
    err = user_error([str(path)], capsys)
    assert f"{path}: demo 0: spans" in err and "pass --units mm" in err

    short = tmp_path / "short.npz"
    with open(short, "wb") as fh:
        np.savez(fh, lengths=np.array([good[0].shape[0], 5]),
                 positions=np.concatenate([good[0], good[1][:5]]), dt=np.array(DT),
                 metadata_json=np.array('{"format_version": 1, "kind": "demos"}'))  # fmt: skip
    err = user_error([str(short)], capsys)
    assert f"{short}: demo 1 has 5 samples, need >= 10" in err

    single = save_demos(tmp_path / "single.npz", good[:1], dt=DT)
    err = user_error([str(single)], capsys)
    assert str(single) in err and "need >= 2" in err


def test_scene_file_errors(
    csv_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = csv_folder
    err = user_error([str(folder), "--xml-file", str(tmp_path / "none.xml")], capsys)
    assert f"--xml-file {tmp_path / 'none.xml'} does not exist" in err
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody>")
    err = user_error([str(folder), "--xml-file", str(broken)], capsys)
    assert str(broken) in err and "not a loadable MJCF scene" in err
