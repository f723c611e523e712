"""``--methods`` entries with their own parameters, and a methods comparison ranks people.

* ``NAME?KEY=VALUE&...`` is one arm of the comparison, its label the entry itself; its
  parameters are the env's ``assistance_params`` for that method only, over the run's own;
* errors name the entry and what is valid (one line, exit status 2 from the CLI);
* ``pvf benchmark --methods ...`` without ``--operators`` runs the people alone.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pvf_gym.benchmark.design import check_methods, make_kwargs, method_entry
from pvf_gym.cli.benchmark import DEFAULT_OPERATORS, resolve_operators


def test_method_entry_by_hand() -> None:
    assert method_entry("paper") == ("paper", {})
    assert method_entry("escape?escape_factor=50&rate=2.5") == (
        "escape",
        {"escape_factor": 50, "rate": 2.5},
    )
    assert method_entry("blend?arbitration=aggressive") == ("blend", {"arbitration": "aggressive"})
    for bad, text in (
        ("escape?escape_factor", "method parameter 'escape_factor' must be KEY=VALUE"),
        ("escape?rate=1&rate=2", "method parameter 'rate' given twice"),
        ("escape?", "nothing after '?'"),
    ):
        with pytest.raises(ValueError, match="--methods entry") as err:
            method_entry(bad)
        assert text in str(err.value)


def test_each_method_gets_its_own_parameters_in_multi_only() -> None:
    run = {"assistance_params": {"rate": 3.0}, "k": 600.0}
    multi = make_kwargs(run, "multi", "escape?escape_factor=50")
    assert multi["assistance_method"] == "escape"
    assert multi["assistance_params"] == {"rate": 3.0, "escape_factor": 50}
    assert run["assistance_params"] == {"rate": 3.0}  # the run's own dict is not changed
    assert make_kwargs(run, "multi", "escape")["assistance_params"] == {"rate": 3.0}
    assert "assistance_params" not in make_kwargs(run, "single", "")
    assert "assistance_method" not in make_kwargs({}, "multi", "paper")


def test_check_methods_names_a_bad_entry() -> None:
    assert check_methods(("paper", "escape?escape_factor=50")) == ("paper", "escape?escape_factor=50")
    with pytest.raises(ValueError, match="unknown --methods"):
        check_methods(("nope?x=1",))


def test_a_comparison_of_methods_defaults_to_the_people() -> None:
    assert resolve_operators(None, ("paper",)) == DEFAULT_OPERATORS
    assert resolve_operators(None, ("paper", "escape")) == "population"
    assert resolve_operators("ppo", ("paper", "escape")) == "ppo"


def pvf(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = str(Path(sys.executable).with_name("pvf"))
    return subprocess.run([exe, *args], cwd=cwd, capture_output=True, text=True, timeout=600)


def test_benchmark_runs_methods_with_their_parameters(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = pvf("benchmark", "--methods", "escape,escape?escape_factor=400", "--users", "1",
               "--episodes", "1", "--modes", "multi", "--tasks", "upper", "--no-progress",
               "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = (out / "episodes.csv").read_text().splitlines()
    header = rows[0].split(",")
    methods = {r.split(",")[header.index("method")] for r in rows[1:]}
    assert methods == {"escape", "escape?escape_factor=400"}
    design = json.loads((out / "design.json").read_text())
    assert design["methods"] == ["escape", "escape?escape_factor=400"]
    assert "ppo" not in json.dumps(design) and "user0" in json.dumps(design)
    # the two arms are the same person on the same seed: only the method's parameter differs
    effort = {r.split(",")[header.index("method")]: float(r.split(",")[header.index("effort_Ns")])
              for r in rows[1:]}  # fmt: skip
    assert effort["escape"] != effort["escape?escape_factor=400"]
    bad = pvf("benchmark", "--methods", "escape?escape_factor", "--out", str(tmp_path / "bad"),
              cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0
    assert "--methods entry 'escape?escape_factor'" in bad.stderr
    assert not (tmp_path / "bad").exists()
