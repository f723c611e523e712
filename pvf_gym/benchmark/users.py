"""``users.csv``: each synthetic user's parameters, and the reliance terciles of ``--by reliance``.

An operator says what its parameters are with ``parameters() -> {name: value}`` (the people
of :mod:`agents.person`: ``arm_stiffness``, ``reliance``, ...), or a dataclass ``params``
(the scripted users of :mod:`agents.human`); a trained policy or a user's own operator
without either has empty cells. One row per operator, one column per parameter, the names
as the operators give them, in order of first appearance.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pvf_gym.benchmark.design import OperatorSpec
from pvf_gym.files import atomic_write

USERS_FILE = "users.csv"
"""Name of the parameters file in a benchmark folder."""
FIXED_COLUMNS = ("user", "factory")
"""The columns before the parameters."""


def operator_parameters(operator: Any) -> dict[str, Any]:
    """An operator's parameters by name: ``parameters()``, else a dataclass ``params``, else {}."""
    method = getattr(operator, "parameters", None)
    if callable(method):
        return dict(method())
    params = getattr(operator, "params", None)
    if dataclasses.is_dataclass(params) and not isinstance(params, type):
        return dataclasses.asdict(params)
    return {}


def write_users(
    path: Path, specs: Sequence[OperatorSpec], params: Sequence[Mapping[str, Any]]
) -> Path:
    """Write ``users.csv`` atomically: one row per operator spec with its parameters."""
    columns: list[str] = list(FIXED_COLUMNS)
    for entry in params:
        columns += [k for k in entry if k not in columns]
    with atomic_write(path) as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for spec, entry in zip(specs, params, strict=True):
            writer.writerow({"user": spec.name, "factory": spec.factory, **dict(entry)})
    return path


def read_users(path: Path) -> list[dict[str, str]]:
    """The rows of a ``users.csv`` (values as text; empty where an operator has no such parameter)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def reliance_groups(
    params: Mapping[str, Mapping[str, Any]], others: Mapping[str, str] | None = None
) -> dict[str, str]:
    """User → reliance tercile label, for ``pvf benchmark --by reliance``.

    The users with a ``reliance`` parameter are sorted by it and cut into three groups of
    nearly equal size (the sample terciles), each labelled with its range, e.g.
    ``"reliance T1 (0.04-0.32)"``; every other operator goes to its group in ``others``
    (e.g. the operator groups of ``--by operator``), else to a group of its own name.
    """
    others = others or {}
    rated = sorted(
        ((float(p["reliance"]), user) for user, p in params.items() if _number(p.get("reliance"))),
        key=lambda item: (item[0], item[1]),
    )
    groups: dict[str, str] = {}
    n = len(rated)
    for k in range(3):
        part = rated[(k * n) // 3 : ((k + 1) * n) // 3]
        if part:
            label = f"reliance T{k + 1} ({part[0][0]:.2f}-{part[-1][0]:.2f})"
            groups.update({user: label for _, user in part})
    ordered = [user for _, user in rated] + [user for user in params if user not in groups]
    return {user: groups.get(user, others.get(user, user)) for user in ordered}


def _number(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False
