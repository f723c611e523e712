"""How many threads step a batch of copies: chosen by timing the batch itself.

Whether a second thread pays depends on what the machine is doing, not only on the batch
size. Measured with ``scripts/bench_vector.py`` on this project's 2-core machine: with a
core free, two threads step N = 2 copies almost twice as fast as one; while other processes
hold both cores, handing a slice to a second thread costs more than it saves, and the same
N = 2 batch stepped slower on two threads than on one. A fixed rule is wrong in one of the
two cases, so :class:`ThreadChooser` times the candidates on the batch's own steps and keeps
the faster, trying again every ``recheck`` steps in case the machine's load changed.

Results never depend on the choice: every copy's arithmetic is the same on any thread.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class ThreadChooser:
    """Alternate the thread counts ``candidates`` for ``trials`` timed steps each, then keep
    the one of lowest median step time until ``recheck`` more steps have passed.

    ``candidates`` with a single entry is a fixed choice (nothing is timed).
    """

    def __init__(self, candidates: Sequence[int], trials: int = 6, recheck: int = 5000) -> None:
        if not candidates or min(candidates) < 1:
            raise ValueError(f"thread counts {list(candidates)} must be >= 1")
        self.candidates = tuple(dict.fromkeys(int(c) for c in candidates))
        self.trials = int(trials)
        self.recheck = int(recheck)
        self.chosen = self.candidates[0]
        self._times: dict[int, list[float]] = {c: [] for c in self.candidates}
        self._since_choice = 0
        self._trying = len(self.candidates) > 1

    def next(self) -> int:
        """The thread count for the coming step."""
        if not self._trying:
            return self.chosen
        counts = {c: len(t) for c, t in self._times.items()}
        return min(self.candidates, key=lambda c: counts[c])

    def record(self, threads: int, seconds: float) -> None:
        """The step just run on ``threads`` threads took ``seconds``."""
        if not self._trying:
            self._since_choice += 1
            if len(self.candidates) > 1 and self._since_choice >= self.recheck:
                self._trying = True
                self._times = {c: [] for c in self.candidates}
            return
        self._times[threads].append(seconds)
        if all(len(t) >= self.trials for t in self._times.values()):
            self.chosen = min(self.candidates, key=lambda c: float(np.median(self._times[c])))
            self._trying = False
            self._since_choice = 0
