"""The thread count of a batch step is picked by timing the batch's own steps."""

from __future__ import annotations

import pytest

from pvf_gym.envs.threads import ThreadChooser


def _run(chooser: ThreadChooser, cost: dict[int, float], steps: int) -> list[int]:
    used = []
    for _ in range(steps):
        k = chooser.next()
        used.append(k)
        chooser.record(k, cost[k])
    return used


def test_it_alternates_then_keeps_the_faster_count() -> None:
    chooser = ThreadChooser((1, 2), trials=3, recheck=100)
    used = _run(chooser, {1: 2.0e-4, 2: 1.1e-4}, 20)
    assert sorted(used[:6]) == [1, 1, 1, 2, 2, 2], "each count is timed 3 times first"
    assert set(used[6:]) == {2} and chooser.chosen == 2
    slow_threads = ThreadChooser((1, 2), trials=3, recheck=100)
    assert set(_run(slow_threads, {1: 1.0e-4, 2: 3.0e-4}, 20)[6:]) == {1}


def test_the_median_decides_not_one_outlier() -> None:
    chooser = ThreadChooser((1, 2), trials=3)
    times = {1: [1.0, 1.0, 1.0], 2: [0.1, 5.0, 5.0]}  # one lucky fast step of two threads
    for i in range(3):
        for k in (1, 2):
            chooser.record(k, times[k][i])
    assert chooser.chosen == 1


def test_it_times_again_after_recheck_steps() -> None:
    chooser = ThreadChooser((1, 2), trials=2, recheck=10)
    _run(chooser, {1: 1.0, 2: 2.0}, 4)
    assert chooser.chosen == 1
    used = _run(chooser, {1: 2.0, 2: 1.0}, 10 + 4 + 3)  # the load changed
    assert 2 in used[10:14] and chooser.chosen == 2


def test_a_single_candidate_is_a_fixed_choice() -> None:
    chooser = ThreadChooser((2,))
    assert set(_run(chooser, {2: 1.0}, 50)) == {2}
    with pytest.raises(ValueError, match="must be >= 1"):
        ThreadChooser((0, 2))
