"""A library that grows: demos one at a time, a new path, thresholds, files, CLI.

The demos are the scripted teacher's (``agents.teacher``, the cupboard's former shipped
demos, kept in ``tests/data``): their repeatability, 7-20 mm RMS between demos of a shelf,
is what :data:`pvf_gym.guides.grow.REPEATABILITY` was measured on. The shipped demos now
come from 20 people whose routes spread by several centimetres (a shelf's demos grow into
about six guides each at the default repeatability)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from pvf_gym.cli import main
from pvf_gym.guides import GuideLibrary, cluster_purity, load_demos, save_csv_folder
from pvf_gym.guides.demos import DemoSet
from pvf_gym.guides.grow import DemoReport, grow_library, relative_likelihoods
from pvf_gym.guides.library import TrainingDemo
from pvf_gym.paths import asset_path

FAST = {"n_components": 3, "fit_samples_per_demo": 50}


TEACHER_DEMOS = Path(__file__).parent / "data" / "teacher_cupboard_demos.npz"


@pytest.fixture(scope="module")
def shipped() -> DemoSet:
    """The teacher's 20 demos, 10 per shelf (see the module docstring)."""
    return load_demos(TEACHER_DEMOS)


@pytest.fixture(scope="module")
def shuffled(shipped: DemoSet) -> tuple[list[np.ndarray], list[str]]:
    order = np.random.default_rng(7).permutation(len(shipped))
    return [shipped.trajectories[i] for i in order], [shipped.tasks[i] for i in order]


@pytest.fixture(scope="module")
def grown(
    shuffled: tuple[list[np.ndarray], list[str]],
) -> tuple[GuideLibrary, list[DemoReport]]:
    """The shipped demos added one call at a time, with the default settings."""
    library, reports = grow_library(shuffled[0][:1], seed=0)
    for j, demo in enumerate(shuffled[0][1:], start=1):
        library, (report,) = grow_library([demo], library, seed=0)
        reports.append(dataclasses.replace(report, index=j))
    return library, reports


def new_path(start: np.ndarray, seed: int = 0) -> np.ndarray:
    """A reach from the shipped demos' start to a point 50 cm away from both shelves."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, 1200)
    tau = 10 * u**3 - 15 * u**4 + 6 * u**5
    goal, bulge = np.array([0.40, -0.70, 0.75]), np.array([0.0, -0.10, 0.08])
    path = start + np.outer(tau, goal - start) + np.outer(np.sin(np.pi * tau), bulge)
    return path + rng.normal(0.0, 3e-4, path.shape)


def few(shipped: DemoSet) -> list[np.ndarray]:
    """Three demos of each shelf, alternating."""
    return [shipped.trajectories[i] for i in (0, 10, 1, 11, 2, 12)]


def assert_same_library(a: GuideLibrary, b: GuideLibrary) -> None:
    assert a.names == b.names
    for ga, gb in zip(a.gmms, b.gmms, strict=True):
        assert ga.priors.tobytes() == gb.priors.tobytes()
        assert ga.means.tobytes() == gb.means.tobytes()
        assert ga.covariances.tobytes() == gb.covariances.tobytes()
    for ta, tb in zip(a.training, b.training, strict=True):
        assert len(ta) == len(tb)
        for da, db in zip(ta, tb, strict=True):
            assert da.phases.tobytes() == db.phases.tobytes()
            assert da.positions.tobytes() == db.positions.tobytes()
            assert da.replayed == db.replayed


def test_shuffled_shipped_demos_grow_into_two_pure_guides(
    shuffled: tuple[list[np.ndarray], list[str]], grown: tuple[GuideLibrary, list[DemoReport]]
) -> None:
    library, reports = grown
    tasks = shuffled[1]
    assert len(library) == 2 and library.names == ["guide_0", "guide_1"]
    guide_of = [library.names.index(r.guide) for r in reports]
    assert cluster_purity(guide_of, tasks) == 1.0
    assert [r.action for r in reports].count("created") == 2
    assert reports[0].action == "created" and reports[0].relative_likelihoods == {}
    assert [len(t) for t in library.training] == [10, 10]
    for r in reports[1:]:
        best = max(r.relative_likelihoods.values())
        assert (r.action == "updated") == (best >= 0.3)
        if r.action == "updated":
            assert r.relative_likelihoods[r.guide] == best
            others = [v for k, v in r.relative_likelihoods.items() if k != r.guide]
            assert all(v < 1e-6 for v in others)  # the other shelf is far below 0.3
    events = library.metadata["growth"]["events"]
    assert [e["guide"] for e in events] == [r.guide for r in reports]
    assert library.metadata["growth"]["settings"]["merge_threshold"] == 0.3
    ends, _, _ = library.evaluate(np.ones(2))
    for g in range(2):
        mine = [d[-1] for d, k in zip(shuffled[0], guide_of, strict=True) if k == g]
        assert np.linalg.norm(ends[g] - np.mean(mine, axis=0)) < 0.01


def test_a_demo_of_a_new_path_creates_a_third_guide(
    shipped: DemoSet, grown: tuple[GuideLibrary, list[DemoReport]]
) -> None:
    library, _ = grown
    demo = new_path(shipped.trajectories[0][0])
    bigger, (report,) = grow_library([demo], library)
    assert report.action == "created" and report.guide == "guide_2"
    assert max(report.relative_likelihoods.values()) < 1e-6
    assert len(bigger) == 3 and len(library) == 2  # the old library is unchanged
    kept = GuideLibrary(bigger.gmms[:2], bigger.names[:2], training=bigger.training[:2])
    assert_same_library(kept, library)
    end, _, _ = bigger.evaluate(np.ones(3))
    assert np.linalg.norm(end[2] - demo[-1]) < 0.01
    named, (report,) = grow_library([demo], library, new_names=["side"])
    assert named.names == ["guide_0", "guide_1", "side"] and report.guide == "side"
    assert "created guide 'side'" in report.describe()


def test_threshold_zero_merges_all_and_one_never_merges(shipped: DemoSet) -> None:
    demos = few(shipped)
    one, reports = grow_library(demos, merge_threshold=0.0, **FAST)
    assert len(one) == 1 and [r.action for r in reports][1:] == ["updated"] * 5
    assert len(one.training[0]) == 6
    each, reports = grow_library(demos, merge_threshold=1.0, **FAST)
    assert len(each) == 6 and all(r.action == "created" for r in reports)
    assert each.names == [f"guide_{k}" for k in range(6)]
    assert "threshold 1 never merges" in reports[2].describe()


def test_deterministic_for_a_seed_in_one_call_or_one_at_a_time(shipped: DemoSet) -> None:
    demos = few(shipped)
    a, ra = grow_library(demos, seed=3, **FAST)
    b, rb = grow_library([d.copy() for d in demos], seed=3, **FAST)
    assert_same_library(a, b)
    assert [r.as_json() for r in ra] == [r.as_json() for r in rb]
    c, _ = grow_library(demos[:2], seed=3, **FAST)
    for d in demos[2:]:
        c, _ = grow_library([d], c, seed=3, **FAST)
    assert_same_library(a, c)
    assert len(a) == 2 and [len(t) for t in a.training] == [3, 3]


def test_grown_library_round_trips_and_keeps_growing(shipped: DemoSet, tmp_path: Path) -> None:
    demos = few(shipped)
    lib, _ = grow_library(demos[:4], **FAST)
    back = GuideLibrary.load(lib.save(tmp_path / "grown.npz"))
    assert_same_library(lib, back)
    assert back.metadata["growth"] == json.loads(json.dumps(lib.metadata["growth"]))
    direct, _ = grow_library(demos[4:], lib, **FAST)
    reloaded, _ = grow_library(demos[4:], back, **FAST)
    assert_same_library(direct, reloaded)
    assert len(reloaded.metadata["growth"]["events"]) == 6


def test_batch_library_is_replayed_then_updated(shipped: DemoSet) -> None:
    batch = GuideLibrary.load(asset_path("cupboard_guides.npz"))
    assert batch.training == ((), ())  # pvf guides learn keeps no demos
    demo = shipped.trajectories[3]  # an upper-shelf demo
    assert shipped.tasks[3] == "upper"
    rels = relative_likelihoods(demo, batch)
    assert rels["upper"] > 0.3 > 1e-6 > rels["lower"]
    grown, (report,) = grow_library([demo], batch, seed=1)
    assert report.action == "updated" and report.guide == "upper"
    learned_from = len(batch.metadata["diagnostics"]["guides"][0]["demos"])  # 40 people's
    assert report.n_demos == learned_from + 1 and report.k_rule.startswith("kept")
    upper = grown.training[0]
    assert [d.replayed for d in upper] == [True] * learned_from + [False]
    assert grown.gmms[0].n_components == batch.gmms[0].n_components
    assert grown.training[1] == ()
    assert grown.gmms[1].means.tobytes() == batch.gmms[1].means.tobytes()
    again, _ = grow_library([demo], batch, seed=1)
    assert_same_library(grown, again)
    mu_old, _, _ = batch.evaluate(np.full(2, 0.5))
    mu_new, _, _ = grown.evaluate(np.full(2, 0.5))
    assert np.linalg.norm(mu_old[0] - mu_new[0]) < 0.01  # one demo in 41 moves it little


def test_input_errors(shipped: DemoSet) -> None:
    demos = few(shipped)
    lib, _ = grow_library(demos[:2], **FAST)
    for bad in (-0.1, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match="merge_threshold"):
            grow_library(demos, merge_threshold=bad)
    with pytest.raises(ValueError, match="no demonstrations"):
        grow_library([])
    with pytest.raises(ValueError, match="demo 1 has 9 samples"):
        grow_library([demos[0], demos[1][:9]], lib)
    with pytest.raises(ValueError, match="already guides"):
        grow_library(demos[2:3], lib, new_names=["guide_0"])
    with pytest.raises(ValueError, match="distinct"):
        grow_library(demos, new_names=["a", "a"])
    with pytest.raises(ValueError, match="n_components"):
        grow_library(demos, n_components=0)
    with pytest.raises(ValueError, match="keeps its own floor"):
        grow_library(demos[2:3], lib, phase_var_floor=1e-3)
    with pytest.raises(ValueError, match="repeatability"):
        grow_library(demos, repeatability=-1.0)


def test_training_arrays_in_files(shipped: DemoSet, tmp_path: Path) -> None:
    lib, _ = grow_library(few(shipped)[:2], **FAST)
    path = lib.save(tmp_path / "lib.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    assert arrays["training_guides"].tolist() == [0, 1]
    assert arrays["training_lengths"].sum() == arrays["training_phases"].shape[0]
    old = {k: v for k, v in arrays.items() if not k.startswith("training_")}
    with open(tmp_path / "old.npz", "wb") as fh:
        np.savez(fh, **old)
    assert GuideLibrary.load(tmp_path / "old.npz").training == ((), ())
    broken = dict(arrays)
    broken.pop("training_replayed")
    with open(tmp_path / "broken.npz", "wb") as fh:
        np.savez(fh, **broken)
    with pytest.raises(ValueError, match=r"broken\.npz.*training data incomplete"):
        GuideLibrary.load(tmp_path / "broken.npz")
    arrays["training_guides"] = np.array([0, 5])
    with open(tmp_path / "bad.npz", "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError, match=r"bad\.npz.*training_guides in 0\.\.1"):
        GuideLibrary.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        TrainingDemo(np.array([0.0, 1.5]), np.zeros((2, 3)))


def test_cli_add_prints_a_line_per_demo_and_writes_atomically(
    shipped: DemoSet, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from pvf_gym.guides import save_demos

    demos = few(shipped)
    npz = save_demos(tmp_path / "set.npz", demos[:2], shipped.dt, ["upper", "lower"])
    folder = tmp_path / "csv"
    save_csv_folder(folder, DemoSet(demos[2:4], [np.arange(len(d)) * shipped.dt for d in demos[2:4]], shipped.dt))  # fmt: skip
    single = tmp_path / "one.csv"
    rows = ["t,x,y,z"] + [
        f"{k * 0.002!r},{x!r},{y!r},{z!r}" for k, (x, y, z) in enumerate(demos[4].tolist())
    ]
    single.write_text("\n".join(rows) + "\n")
    lib = tmp_path / "lib.npz"
    argv = ["guides", "add", str(npz), str(folder), str(single), "--library", str(lib)]
    assert main([*argv, "--components", "3"]) == 0
    out = capsys.readouterr().out
    assert "5 demos added to an empty library" in out
    assert f"{npz}[0]: created guide 'guide_0' (first guide)" in out
    assert f"{npz}[1]: created guide 'guide_1'" in out
    assert f"{folder / 'demo_000.csv'}: updated guide 'guide_0'" in out
    assert f"{single}: updated guide 'guide_0'" in out
    assert "purity" not in out  # the CSV demos carry no tasks
    grown = GuideLibrary.load(lib)
    assert grown.names == ["guide_0", "guide_1"] and [len(t) for t in grown.training] == [3, 2]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []

    side = tmp_path / "side.npz"
    save_demos(side, [new_path(demos[0][0])], shipped.dt)
    out_path = tmp_path / "three.npz"
    assert main(["guides", "add", str(side), "--library", str(lib), "--out", str(out_path),
                 "--names", "side", "--components", "3"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert f"{side}[0]: created guide 'side'" in out
    assert GuideLibrary.load(out_path).names == ["guide_0", "guide_1", "side"]
    assert GuideLibrary.load(lib).names == ["guide_0", "guide_1"]  # --out leaves it


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--merge-threshold", "1.5"], "--merge-threshold must lie in [0, 1], got 1.5"),
        (["--merge-threshold", "nan"], "--merge-threshold must lie in [0, 1]"),
        (["--components", "0"], "--components must be >= 1"),
        (["--names", "a b"], "--names"),
    ],
)
def test_cli_flag_errors_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    lib = tmp_path / "lib.npz"
    with pytest.raises(SystemExit) as info:
        main(["guides", "add", str(asset_path("cupboard_demos.npz")), "--library", str(lib), *extra])  # fmt: skip
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pvf guides add: ") and message in err and "\n" not in err
    assert not lib.exists()


def test_cli_file_errors_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    demos = str(asset_path("cupboard_demos.npz"))
    empty = tmp_path / "empty"
    empty.mkdir()
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    demo = load_demos(asset_path("cupboard_demos.npz")).trajectories[0]
    in_mm = tmp_path / "in_mm.csv"
    lines = [
        f"{0.002 * k!r},{x!r},{y!r},{z!r}" for k, (x, y, z) in enumerate((1e3 * demo).tolist())
    ]
    in_mm.write_text("t,x,y,z\n" + "\n".join(lines) + "\n")
    cases = [
        ([str(tmp_path / "missing.npz"), "--library", str(tmp_path / "l.npz")], "missing.npz"),
        ([str(in_mm), "--library", str(tmp_path / "l.npz")], f"{in_mm}: spans"),
        ([str(empty), "--library", str(tmp_path / "l.npz")], "no .csv demo files"),
        ([demos, "--library", str(junk)], "junk.npz"),
        ([demos, "--library", str(tmp_path / "lib.zip")], "must end in .npz"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) as info:
            main(["guides", "add", *argv])
        assert info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, err
    assert main(["guides", "add", str(in_mm), "--units", "mm", "--library", str(tmp_path / "mm.npz")]) == 0  # fmt: skip
    end, _, _ = GuideLibrary.load(tmp_path / "mm.npz").evaluate(np.ones(1))
    assert np.linalg.norm(end[0] - demo[-1]) < 0.01
