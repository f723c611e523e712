"""The summary ``pvf stability`` prints, in words and rounded numbers.

``stability.json`` keeps the short keys and full precision (``paper``, ``full``,
``condition20_fraction``, ...); the printed summary names each quantity and rounds it to
what the tolerances make meaningful.
"""

from __future__ import annotations

from typing import Any

from pvf_gym.assist import DEFAULT_METHOD
from pvf_gym.stability.trials import CONVERGED_P
from pvf_gym.text import count

STORAGE_LABELS = {
    "paper": "V + T, V of eq. (12): kinetic energy and guide springs",
    "full": "H + T, H = V + the orientation and posture springs' energy",
}
"""What each checked storage is (keys of ``stability.json``'s ``candidates``)."""

WORK_LABELS = {
    "joint_friction": "joint friction",
    "weight_changes": "weight changes (D of eq. 14)",
    "weight_injection": "weight changes that raised the storage (D > 0)",
    "removal_work": "a method's force without a potential (escape's tangent removal)",
}
"""The mean work terms per trial (keys of ``stability.json``'s ``mean_work``)."""


def _percent(fraction: float | None) -> str:
    return "no informative step" if fraction is None else f"{100 * fraction:.1f} %"


def summary_lines(
    res: dict[str, Any], seconds: float, workers: int, wall: float, frozen: bool, tank: bool
) -> list[str]:
    """The printed summary of a ``pvf stability`` result ``res`` (see :func:`~pvf_gym.stability.report.run_stability`)."""
    n = res["trials"]
    converged = ", ".join(
        count(k, "trial") + (" at no guide" if name == "none" else f" on '{name}'")
        for name, k in res["converged"].items()
    )
    mechanisms = "fixed (Section V.A)" if frozen else "moving (Section V.C)"
    method = res.get("parameters", {}).get("assistance_method", DEFAULT_METHOD)
    lines = [
        f"{count(n, 'trial')} of {seconds:g} s on {count(workers, 'worker')}: {wall:.1f} s",
        f"where the arm came to rest (final p > {CONVERGED_P:g}): {converged}",
        f"virtual mechanisms {mechanisms}, energy tank {'on' if tank else 'off'}; storages "
        "checked at every step (* = the summary's --storage):",
    ]
    if method != DEFAULT_METHOD:
        lines.insert(2, f"assistance method in 'multi': {method}")
    for name, c in res["candidates"].items():
        mark = "*" if name == res["storage"] else " "
        lines += [
            f" {mark} {name}: {STORAGE_LABELS.get(name, name)}",
            f"     rose beyond the integration tolerance in {c['lyapunov_violations']} of "
            f"{count(n, 'trial')}: {count(c['violating_steps'], 'rising step')}, "
            f"{c['rises_without_positive_D']} without D > 0, {c['rises_beyond_D']} by more "
            f"than D; largest one-step change {c['max_dV']:+.2g} J",
        ]
    lines += [
        f"condition (20) held on {_percent(res['condition20_fraction'])} of the informative "
        f"steps; eq. (25) agreed on {_percent(res['eq25_agreement'])}",
        f"largest integration residual: {res['max_integration_residual_ratio']:.2f} of the "
        "tolerance (below 1: the tolerance covers it)",
        "mean work per trial: "
        + ", ".join(
            f"{WORK_LABELS.get(key, key)} {value:.3g} J"
            for key, value in res["mean_work"].items()
            if key != "removal_work" or value != 0.0  # only methods with such a force
        ),
    ]
    return lines
