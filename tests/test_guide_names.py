"""Naming guides from the demo files: ``high_3.csv`` names its cluster ``high``.

``--names`` must follow the cluster order, known only after a first run; the files' common
prefix needs none. By default the scene's goal sites name the guides when unambiguous,
then the file names, else ``guide_0..``; the listing says which rule named each guide.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_learn_own_task import REACHES, learn, reach, user_error, write_csv

from pvf_gym.guides import GuideLibrary
from pvf_gym.guides.learn import file_prefix, names_from_files

TASKS = ("high", "left", "low")


@pytest.fixture(scope="module")
def named_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[int]]:
    """18 CSV demos of the three reaches, 6 each, files named ``<task>_<k>.csv``."""
    folder = tmp_path_factory.mktemp("named") / "csv"
    folder.mkdir()
    rng = np.random.default_rng(3)
    truth = [int(k) for k in rng.permutation(np.repeat(np.arange(3), 6))]
    for i, shape in enumerate(truth):
        write_csv(folder / f"{TASKS[shape]}_{i}.csv", *reach(rng, shape))
    return folder, truth


@pytest.mark.parametrize(
    ("name", "prefix"),
    [("high_3.csv", "high"), ("high-03.csv", "high"), ("high3.csv", "high"),
     ("shelf_a_12.csv", "shelf_a"), ("high.csv", "high"), ("7.csv", "")],
)  # fmt: skip
def test_file_prefix(name: str, prefix: str) -> None:
    assert file_prefix(name) == prefix


def test_names_from_files_rules() -> None:
    files = ["a_1.csv", "b_1.csv", "a_2.csv", "b_2.csv"]
    assert names_from_files(files, [0, 1, 0, 1]) == (["a", "b"], None)
    names, why = names_from_files(files, [0, 0, 1, 1])
    assert names == ["guide_0", "guide_1"] and why == "cluster 0 mixes the file-name prefixes 'a', 'b'"
    names, why = names_from_files(["a_1.csv", "a_2.csv"], [0, 1])
    assert why == "clusters 0 and 1 share the file-name prefix 'a'"
    assert names_from_files(["1.csv", "2.csv"], [0, 0])[1] == "cluster 0's files (1.csv, ...) give no usable name ''"
    assert names_from_files(None, [0, 1])[1] == "the demos come from an .npz set, not from named files"


def _assert_named_after(lib: GuideLibrary, names: tuple[str, ...]) -> None:
    """Each guide ends where the reach its name stands for ends (names[k] is reach k)."""
    ends, _, _ = lib.evaluate(np.ones(len(lib)))
    for i, name in enumerate(lib.names):
        assert np.linalg.norm(ends[i] - REACHES[names.index(name)][1]) < 0.02, (name, ends[i])


def test_by_default_the_file_names_name_the_guides_and_each_rule_is_said(
    named_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = named_folder
    out = learn([str(folder), "--out", str(tmp_path / "lib.npz")], capsys)
    lib = GuideLibrary.load(tmp_path / "lib.npz")
    assert sorted(lib.names) == sorted(TASKS)
    _assert_named_after(lib, TASKS)
    want = lib.names
    naming = lib.metadata["naming"]
    assert naming["rule"] == "file-name prefix"
    assert "from its nearest goal" in naming["goal_sites_reason"]  # the cupboard's goals: far
    for c, name in enumerate(want):
        line = f"    named by the file-name prefix '{name}' of its 6 demos ({name}_"
        assert line in out and naming["per_guide"][c].startswith(line.strip()[len("named by "):])
    assert "note:" not in out


def test_names_from_files_flag_overrides_goal_sites(
    named_folder: tuple[Path, list[int]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, _ = named_folder
    sites = "".join(f'<site name="goal_{t}" pos="{" ".join(map(str, REACHES[k][1]))}"/>'
                    for t, k in (("top", 0), ("shelf", 1), ("bin", 2)))  # fmt: skip
    xml = tmp_path / "mine.xml"
    xml.write_text(f"<mujoco><worldbody>{sites}</worldbody></mujoco>")
    out = learn([str(folder), "--xml-file", str(xml), "--out", str(tmp_path / "a.npz")], capsys)
    by_goal = GuideLibrary.load(tmp_path / "a.npz")
    _assert_named_after(by_goal, ("top", "shelf", "bin"))
    assert by_goal.metadata["naming"]["rule"] == "nearest goal site"
    assert "named by the goal site goal_" in out
    learn([str(folder), "--xml-file", str(xml), "--names-from-files",
           "--out", str(tmp_path / "b.npz")], capsys)  # fmt: skip
    by_file = GuideLibrary.load(tmp_path / "b.npz")
    _assert_named_after(by_file, TASKS)
    assert by_file.metadata["naming"]["rule"] == "--names-from-files"


def test_names_from_files_on_ambiguous_files_is_one_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "csv"
    folder.mkdir()
    rng = np.random.default_rng(5)
    for i in range(6):  # every file is demo_<i>: one prefix for every cluster
        write_csv(folder / f"demo_{i}.csv", *reach(rng, i % 3))
    lib = tmp_path / "lib.npz"
    err = user_error([str(folder), "--names-from-files", "--components", "3", "--out", str(lib)], capsys)
    assert "--names-from-files: clusters 0 and 1 share the file-name prefix 'demo'" in err
    assert not lib.exists()
    err = user_error([str(folder), "--names-from-files", "--names", "a,b,c"], capsys)
    assert "give --names or --names-from-files, not both" in err
