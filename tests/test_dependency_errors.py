"""An exception from a dependency inside an episode names the project's caller; labels and entries."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from pvf_gym.benchmark.origin import dependency_origin
from pvf_gym.cli import main

HERE = __name__
RUN = ["benchmark", "--episodes", "1", "--tasks", "upper", "--modes", "none", "--no-progress",
       "--workers", "1"]  # fmt: skip


class RepeatsAPoint:
    """Pushes forward; at its third step plans a route that repeats its first point."""

    def reset(self, seed: int | None = None) -> None:
        self.calls = 0

    def plan_route(self, wrist: NDArray[np.float32]) -> CubicSpline:
        """A spline through the wrist twice: scipy refuses the repeated knot."""
        return CubicSpline([0.0, 0.0, 1.0], np.array([wrist, wrist, wrist + 0.1]))

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        self.calls += 1
        if self.calls == 3:
            self.plan_route(obs[:3])
        return np.array([0.2, 0.0, 0.0], dtype=np.float32)


def repeats_a_point() -> RepeatsAPoint:
    """The factory ``pvf benchmark --operators`` imports."""
    return RepeatsAPoint()


def test_a_dependency_error_in_an_episode_names_the_callers_function(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stop:
        main([*RUN, "--operators", f"r={HERE}:repeats_a_point", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and len(err) == 1, err
    line = RepeatsAPoint.plan_route.__code__.co_firstlineno + 2
    assert (f"operator 'r', in RepeatsAPoint.plan_route ({HERE}, line {line}), got ValueError "
            "from scipy.interpolate (`x` must be strictly increasing") in err[0]  # fmt: skip
    assert "at step 3 of task 'upper'" in err[0]


def test_an_error_of_the_callers_own_has_no_origin() -> None:
    def own() -> None:
        raise ValueError("the person's route could not be planned")

    for call, expected in ((own, None), (lambda: np.linalg.cholesky(-np.eye(2)), "numpy.linalg")):
        try:
            call()
        except Exception:  # noqa: BLE001 - any exception, as the benchmark sees it
            origin = dependency_origin(sys.exc_info()[2])
        assert (origin and origin[1]) == expected


def test_an_empty_operator_entry_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for text, k in (("population,,ppo", 2), ("population,", 2), (",population", 1)):
        with pytest.raises(SystemExit) as stop:
            main([*RUN, "--operators", text, "--out", str(tmp_path / "e")])
        err = capsys.readouterr().err.strip().splitlines()
        assert stop.value.code == 2 and len(err) == 1
        assert f"--operators {text!r}: entry {k} is empty" in err[0]
    assert not (tmp_path / "e").exists()
