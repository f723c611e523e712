"""stability.json, the figures, and the full ``pvf stability`` run with its sweeps."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym import files
from pvf_gym.assist import DEFAULT_METHOD
from pvf_gym.stability.analysis import make_specs, run_trials, summarize
from pvf_gym.stability.trials import (
    ABS_TOLERANCE,
    CANDIDATES,
    CONVERGED_P,
    FORMAT_VERSION,
    P_SATURATED,
    TrialConfig,
    guide_surface,
)

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------- files
def write_json_atomic(path: Path, obj: Any) -> Path:
    """Write JSON atomically (see :mod:`pvf_gym.files`)."""
    return files.write_json_atomic(path, obj, indent=1)


REQUIRED_KEYS = ("trials", "lyapunov_violations", "max_dV", "condition20_fraction", "converged")


def load_results(path: Path) -> dict[str, Any]:
    """Read a ``stability.json`` and check its format version and required keys."""
    data = json.loads(Path(path).read_text())
    if data.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path}: format_version {data.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise ValueError(f"{path}: missing keys {missing}")
    return data


def _savefig(fig: Any, path: Path) -> Path:
    return files.savefig_atomic(fig, path, dpi=120)


def _colours(names: Sequence[str]) -> dict[str, str]:
    """One colour per guide in guide order (matplotlib's cycle), grey for "none"."""
    cycle = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
    return {**{n: cycle[i % len(cycle)] for i, n in enumerate(names)}, "none": "tab:gray"}


def plot_basin(
    path: Path, trials: Sequence[dict[str, Any]], rails: Sequence[FloatArray], names: Sequence[str]
) -> Path:
    """Basin of attraction on the guide surface: start points coloured by converged guide."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    surface = guide_surface(rails)
    colours = _colours(names)
    fig, ax = plt.subplots(figsize=(7, 5))
    for rail, name in zip(rails, names, strict=True):
        uv = surface.to_surface(rail)
        ax.plot(uv[:, 0], uv[:, 1], color=colours[name], lw=2.5, label=f"rail '{name}'")
    for label in [*names, "none"]:
        pts = [t["wrist_position"] for t in trials if t["converged"] == label]
        if pts:
            uv = surface.to_surface(np.array(pts))
            ax.scatter(uv[:, 0], uv[:, 1], s=18, color=colours[label], alpha=0.8,
                       edgecolors="k", linewidths=0.3, label=f"→ {label} ({len(pts)})")  # fmt: skip
    ax.set_xlabel("u: arc length along the guides' mean horizontal path [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("Basin of attraction (zero operator force, 'multi')")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    out = _savefig(fig, path)
    plt.close(fig)
    return out


def plot_lyapunov(path: Path, trials: Sequence[dict[str, Any]]) -> Path:
    """The storages of the kept traces against time: V + T and H + T, and the tank's T."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kept = [t for t in trials if "trace" in t]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharex=True)
    panels = {"paper": "paper: V of eq. (12) + T", "full": "full: H = V + E_ori + E_post, + T",
              "tank": "tank energy T"}  # fmt: skip
    for ax, (key, title) in zip(axes, panels.items(), strict=True):
        for t in kept:
            tr = t["trace"]
            ax.plot(tr["t"], np.asarray(tr[key]), lw=1, label=f"#{t['index']} → {t['converged']}")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_yscale("symlog", linthresh=1e-3)
    axes[0].set_ylabel("J")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    out = _savefig(fig, path)
    plt.close(fig)
    return out


def plot_sweeps(path: Path, sweeps: dict[str, Any]) -> Path:
    """Trials with a rise of each storage against k/b, and frozen vs moving mechanisms."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    kb = sweeps.get("kb", [])
    if kb:
        ratio = [r["k"] / r["b"] for r in kb]
        ax = axes[0]
        for cand, style in zip(CANDIDATES, ("o-", "s-"), strict=True):
            frac = [r["summary"]["candidates"][cand]["lyapunov_violations"] / r["summary"]["trials"]
                    for r in kb]  # fmt: skip
            ax.plot(ratio, frac, style, label=f"{cand}: trials with a rise")
        ax.plot(ratio, [r["summary"]["condition20_fraction"] or 0.0 for r in kb], "k--",
                label="condition (20) fraction")  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("k / b [1/s]")
        ax.set_ylabel("fraction")
        ax.set_title("Gain ratio sweep (k = 700 N/m)")
        ax.legend(fontsize=7)
    fr = sweeps.get("frozen", [])
    if fr:
        ax = axes[1]
        labels = ["moving" if not r["frozen_phases"] else "frozen" for r in fr]
        xs = np.arange(len(CANDIDATES))
        for j, (r, lab) in enumerate(zip(fr, labels, strict=True)):
            vals = [r["summary"]["candidates"][c]["lyapunov_violations"] / r["summary"]["trials"]
                    for c in CANDIDATES]  # fmt: skip
            ax.bar(xs + 0.4 * j, vals, width=0.4, label=f"{lab} mechanisms")
        ax.set_xticks(xs + 0.2, CANDIDATES)
        ax.set_ylabel("fraction of trials with a rise beyond tolerance")
        ax.set_title("Section V.A (frozen) vs V.C (moving)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = _savefig(fig, path)
    plt.close(fig)
    return out


@dataclass
class StabilityRun:
    """Parameters of a whole ``pvf stability`` run (recorded in the JSON).

    ``frozen`` and ``energy_tank`` set the main trials' :class:`TrialConfig`; ``storage``
    picks the candidate the top-level summary keys describe (see :func:`summarize`).
    """

    trials: int = 200
    seed: int = 0
    seconds: float = 3.0
    workers: int | None = None
    k: float = 700.0
    b: float = 50.0
    frozen: bool = False
    energy_tank: bool = False
    storage: str = "full"
    guides: str | None = None
    qvel_scale: float = 0.1
    n_traces: int = 6
    kb_sweep: tuple[float, ...] = ()
    frozen_sweep: bool = False
    sweep_trials: int = 40
    assistance_method: str = DEFAULT_METHOD
    assistance_params: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def run_stability(
    run: StabilityRun,
    out: Path,
    progress: Callable[[Iterable[Any], int, str], Iterable[Any]] | None = None,
) -> dict[str, Any]:
    """The main trials, the optional sweeps, ``stability.json`` and the figures in ``out``."""
    if run.storage not in CANDIDATES:
        raise ValueError(f"unknown storage {run.storage!r}; valid: {CANDIDATES}")
    import gymnasium as gym

    import pvf_gym

    probe = gym.make(pvf_gym.ENV_ID, guides=run.guides).unwrapped
    names, rails = probe.guide_names, probe.rails
    probe.close()

    def batch(cfg: TrialConfig, n: int, n_traces: int, label: str) -> list[dict[str, Any]]:
        wrap = None if progress is None else (lambda it, total: progress(it, total, label))
        return run_trials(make_specs(n, run.seed, cfg, n_traces), run.workers, wrap)

    base = TrialConfig(k=run.k, b=run.b, frozen_phases=run.frozen, energy_tank=run.energy_tank,
                       seconds=run.seconds, qvel_scale=run.qvel_scale, guides=run.guides,
                       assistance_method=run.assistance_method,
                       assistance_params=run.assistance_params)  # fmt: skip
    trials = batch(base, run.trials, run.n_traces, "trials")

    def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
        return summarize(rows, names, run.storage)

    result: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        **summary(trials),
        "guide_names": names,
        "parameters": {
            **asdict(run),
            "trial_config": asdict(base),
            "converged_p": CONVERGED_P,
            "p_saturated": P_SATURATED,
            "abs_tolerance": ABS_TOLERANCE,
            "h": 0.002,
            "frame_skip": 1,
        },  # fmt: skip
    }
    sweeps: dict[str, Any] = {}
    if run.kb_sweep:
        sweeps["kb"] = []
        for b in run.kb_sweep:
            rows = batch(TrialConfig(**{**asdict(base), "b": float(b)}), run.sweep_trials, 0,
                         f"k/b={run.k / b:g}")  # fmt: skip
            sweeps["kb"].append({"k": run.k, "b": float(b), "summary": summary(rows)})
    if run.frozen_sweep:
        sweeps["frozen"] = []
        for frozen in (False, True):
            rows = batch(TrialConfig(**{**asdict(base), "frozen_phases": frozen}),
                         run.sweep_trials, 0, f"frozen={frozen}")  # fmt: skip
            sweeps["frozen"].append({"frozen_phases": frozen, "summary": summary(rows)})
    result["sweeps"] = sweeps
    result["per_trial"] = trials
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "stability.json", result)
    plot_basin(out / "basin.png", trials, rails, names)
    plot_lyapunov(out / "lyapunov.png", trials)
    if sweeps:
        plot_sweeps(out / "sweeps.png", sweeps)
    return result
