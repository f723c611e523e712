"""An exception inside an episode: one line naming where, exit 2, the finished rows kept.

The operator :func:`fails` works through its first episodes and raises in a later one,
part-way through, while a flag file exists; the test then deletes the flag and reruns the
same command, which resumes. An operator object counts its own episodes: at ``--batch 1``
one object sees a worker's episodes in turn, at a larger batch each copy has its own. Three exception types (a ValueError, a KeyError, a class of
this module, whose instances need not unpickle in the driver) in this process, on a
spawned process pool and on Ray actors; end to end through ``pvf benchmark`` in this
process and on Ray (the driver's path is the same for every backend).
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from pvf_gym.benchmark.backends import LOOPBACK_ONLY, RayConnection, run_local, run_ray
from pvf_gym.benchmark.design import EpisodeSpec, OperatorSpec
from pvf_gym.benchmark.worker import EpisodeFailure
from pvf_gym.cli import main

HERE = __name__
FAIL_STEP = 7
"""The operator raises computing the action of env step 7 (of its third episode in one
process, of its second where two workers share the four episodes)."""
RUN = ["benchmark", "--episodes", "2", "--tasks", "upper", "--modes", "none,multi",
       "--no-progress"]  # fmt: skip


class OperatorBug(Exception):
    """A user's own exception class."""


ERRORS: dict[str, type[BaseException]] = {"value": ValueError, "key": KeyError, "own": OperatorBug}


class Fails:
    """Pushes up and forward; at step ``step`` of episode ``episode`` raises ``kind``.

    ``episode`` counts this object's episodes; with ``seed`` >= 0 it raises instead in each
    episode of that seed.
    """

    def __init__(self, kind: str, flag: str, episode: int, step: int, seed: int) -> None:
        self.kind, self.flag, self.episode, self.step, self.seed = kind, flag, episode, step, seed
        self.episodes = 0
        self.calls = 0
        self.current: int | None = None

    def reset(self, seed: int | None = None) -> None:
        self.episodes += 1
        self.calls = 0
        self.current = seed

    def _due(self) -> bool:
        if self.seed >= 0:
            return (self.current, self.calls) == (self.seed, self.step)
        return (self.episodes, self.calls) == (self.episode, self.step)

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        self.calls += 1
        if self._due() and os.path.exists(self.flag):
            raise ERRORS[self.kind](f"boom {self.kind}")
        return np.array([0.0, 0.3, 0.3], dtype=np.float32)


def fails(
    kind: str = "value", flag: str = "", episode: int = 3, step: int = FAIL_STEP, seed: int = -1
) -> Fails:
    """The factory ``pvf benchmark --operators`` imports."""
    return Fails(kind, flag, episode, step, seed)


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "episodes.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _fail_then_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str, backend: list[str],
    episode: int, kept: int | None,
) -> None:  # fmt: skip
    """Fail in each operator object's ``episode``-th episode, then resume.

    ``kept``: how many rows the failed run keeps, where the run order fixes it (else fewer
    than the four planned).
    """
    flag, out = tmp_path / "flag", tmp_path / "run"
    flag.touch()
    argv = [*RUN, *backend, "--operators",
            f"{HERE}:fails?kind={kind}&flag='{flag}'&episode={episode}",
            "--out", str(out)]  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2
    assert err.count("\n") == 1, err
    name = ERRORS[kind].__name__
    shown = repr(f"boom {kind}") if kind == "key" else f"boom {kind}"  # str(KeyError) quotes
    assert f"pvf benchmark: operator 'fails' raised {name}: {shown} at step {FAIL_STEP} " in err
    assert f"; the finished episodes are kept in {out / 'episodes.csv'}" in err
    assert "(--debug shows the traceback)" in err
    # The episode it names is a planned one, not among the finished rows.
    planned = json.loads((out / "design.json").read_text())["episodes_planned"]
    named = [p for p in planned
             if f"task 'upper', mode {p['mode']!r}, episode {p['episode']} (seed {p['seed']})" in err]  # fmt: skip
    assert len(named) == 1, err
    rows = _rows(out)
    assert (named[0]["mode"], str(named[0]["episode"])) not in {
        (r["mode"], r["episode"]) for r in rows
    }
    assert len(rows) == kept if kept is not None else len(rows) < 4
    flag.unlink()
    assert main(argv) == 0
    assert len(_rows(out)) == 4
    assert "episodes run" in capsys.readouterr().out


@pytest.mark.parametrize("kind", sorted(ERRORS))
def test_an_operator_error_in_this_process_is_one_line_and_the_run_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    """One object, one worker: it fails in the third episode, after two finished ones."""
    _fail_then_resume(tmp_path, capsys, kind, ["--workers", "1", "--batch", "1"], 3, 2)


def test_an_operator_error_in_a_batch_names_the_copy_that_raised(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Four copies in one batch, an object each: the error names the copy that raised.

    The operator raises in both episodes (modes) of the seed the batch's first copy does not
    have; the first of those in the run order raises first.
    """
    assert main([*RUN, "--operators", f"{HERE}:fails", "--out", str(tmp_path / "plan")]) == 0
    planned = json.loads((tmp_path / "plan" / "design.json").read_text())["episodes_planned"]
    seed = next(p["seed"] for p in planned if p["seed"] != planned[0]["seed"])
    first = next(i for i, p in enumerate(planned) if p["seed"] == seed)
    flag, out = tmp_path / "flag", tmp_path / "run"
    flag.touch()
    argv = [*RUN, "--workers", "1", "--operators", f"{HERE}:fails?flag='{flag}'&seed={seed}",
            "--out", str(out)]  # fmt: skip
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(argv)
    err = capsys.readouterr().err
    p = planned[first]
    assert f"mode {p['mode']!r}, episode {p['episode']} (seed {seed})" in err, err
    assert _rows(out) == []
    flag.unlink()
    assert main(argv) == 0 and len(_rows(out)) == 4


def _three_failures(tmp_path: Path) -> tuple[list[OperatorSpec], list[tuple[int, EpisodeSpec]]]:
    """One operator per exception type, each failing in its first episode, and their items."""
    flag = tmp_path / "flag"
    flag.touch()
    specs = [OperatorSpec(kind, f"{HERE}:fails", {"kind": kind, "flag": str(flag), "episode": 1})
             for kind in sorted(ERRORS)]  # fmt: skip
    items = [(0, EpisodeSpec(kind, i, "upper", "multi", 0, 100 + i, i))
             for i, kind in enumerate(sorted(ERRORS))]  # fmt: skip
    return specs, items


def _check_failures(got: list[Any]) -> None:
    """Each failure came back whole: its type's name, message, step, episode and source."""
    assert all(isinstance(f, EpisodeFailure) for f in got), got
    by_kind = {f.operator: f for f in got}
    assert sorted(by_kind) == sorted(ERRORS)
    for i, kind in enumerate(sorted(ERRORS)):
        f = by_kind[kind]
        assert (f.error_type, f.step, f.source, f.task, f.mode, f.seed) == (
            ERRORS[kind].__name__,
            FAIL_STEP,
            "operator",
            "upper",
            "multi",
            100 + i,
        )
        assert f"boom {kind}" in f.message and "Traceback" in f.traceback
        assert f.describe() == (
            f"operator {kind!r} raised {ERRORS[kind].__name__}: {f.message} at step {FAIL_STEP} "
            f"of task 'upper', mode 'multi', episode 0 (seed {100 + i})")  # fmt: skip


def test_three_exception_types_come_back_whole_from_a_process_pool(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(Path(__file__).parent)  # where a worker finds this module (cwd on its path)
    specs, items = _three_failures(tmp_path)
    got: list[Any] = []
    run_local(items, specs, [{}], 2, got.append)
    _check_failures(got)


def test_debug_prints_the_operators_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    flag = tmp_path / "flag"
    flag.touch()
    with pytest.raises(SystemExit) as exit_info:
        main([*RUN, "--workers", "1", "--debug", "--operators",
              f"{HERE}:fails?kind=own&flag='{flag}'&episode=1", "--out", str(tmp_path / "run")])  # fmt: skip
    err = capsys.readouterr().err
    assert exit_info.value.code == 2
    assert "Traceback (most recent call last)" in err
    assert 'raise ERRORS[self.kind](f"boom {self.kind}")' in err  # the operator's own line
    assert err.strip().splitlines()[-1].startswith("pvf benchmark: operator 'fails' raised")
    assert "--debug shows" not in err


# ------------------------------------------------------------------ Ray
@pytest.fixture(scope="module")
def ray_instance() -> Iterator[Any]:
    """A small local Ray instance (2 CPUs, no dashboard) for the module's Ray tests."""
    os.environ.setdefault(LOOPBACK_ONLY, "0")
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield ray
    ray.shutdown()


def test_three_exception_types_come_back_whole_from_ray_actors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ray_instance: Any
) -> None:
    monkeypatch.chdir(Path(__file__).parent)
    specs, items = _three_failures(tmp_path)
    got: list[Any] = []
    run_ray(items, specs, [{}], 2, got.append, RayConnection(ray_instance, started=False))
    _check_failures(got)


def test_an_operator_error_on_ray_is_one_line_and_the_run_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    ray_instance: Any,
) -> None:  # fmt: skip
    monkeypatch.chdir(Path(__file__).parent)
    _fail_then_resume(tmp_path, capsys, "key", ["--backend", "ray", "--workers", "2"], 1, None)
