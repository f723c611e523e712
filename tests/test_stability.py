"""The stability analysis of Section V checked numerically in the simulator.

The controller is passive: its storage H = V of eq. (12) + the orientation and posture
springs' potentials is the function to watch, plus the tank's energy T when the tank is on.
What is left of the paper's argument is D of eq. (14), the weights' own power.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from pvf_gym import stability as st

NAMES = ["upper", "lower"]


def _cli(*flags: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", "import sys; from pvf_gym.cli import main; sys.exit(main())",
         "stability", *flags],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.fixture(scope="module")
def spline_surface() -> st.GuideSurface:
    import gymnasium as gym

    import pvf_gym

    return st.guide_surface(gym.make(pvf_gym.ENV_ID, guides="spline").unwrapped.rails)


@pytest.fixture(scope="module")
def uneven_guides(tmp_path_factory: pytest.TempPathFactory) -> str:
    """Guides learned from the scripted teacher's demos (``tests/data``), whose tubes are uneven.

    Near their shared start the weights switch fast and H rises without the tank in a few of
    50 trials, which these checks need; on the shipped (people's) guides it rose in none.
    Three components per guide, as the former K rule (the error of the mean) chose for
    these demos: the held-out likelihood rule picks sharper tubes, in which H rose in none.
    """
    from pvf_gym.guides import load_demos
    from pvf_gym.guides.learn import learn_library

    demos = load_demos(Path(__file__).parent / "data" / "teacher_cupboard_demos.npz")
    library, _ = learn_library(
        demos.trajectories, n_components=3, seed=0, tasks=list(demos.tasks or [])
    )
    return str(library.save(tmp_path_factory.mktemp("teacher") / "teacher_guides.npz"))


@pytest.fixture(scope="module")
def junction_region(uneven_guides: str) -> tuple[float, float, float, float]:
    """Starts around the shared beginning of the uneven guides, u < 15 cm.

    There the two tubes overlap with uneven covariances and the weights switch fast:
    in the 1000-trial run every rise of H started within this band or near it.
    """
    import gymnasium as gym

    import pvf_gym

    rails = gym.make(pvf_gym.ENV_ID, guides=uneven_guides).unwrapped.rails
    u0, _, z0, z1 = st.guide_surface(rails).bounds
    return (u0 - 0.08, u0 + 0.15, z0 - 0.08, z1 + 0.08)


@pytest.fixture(scope="module")
def frozen_motion(spline_surface: st.GuideSurface) -> list[dict]:
    """50 seeded 2 s trials, fixed mechanisms (Section V.A), spline guides, starts between and
    around the rails where they are > 10 cm apart (u ≥ 30 % of the path)."""
    u0, u1, z0, z1 = spline_surface.bounds
    cfg = st.TrialConfig(seconds=2.0, guides="spline", frozen_phases=True,
                         region=(u0 + 0.3 * (u1 - u0), u1 - 0.05, z0 - 0.03, z1 + 0.03))  # fmt: skip
    return st.run_trials(st.make_specs(50, 123, cfg), workers=2)


def _junction(region: tuple[float, float, float, float], guides: str, tank: bool) -> list[dict]:
    cfg = st.TrialConfig(seconds=2.0, energy_tank=tank, region=region, guides=guides)
    return st.run_trials(st.make_specs(50, 123, cfg), workers=2)


@pytest.fixture(scope="module")
def moving_motion(
    junction_region: tuple[float, float, float, float], uneven_guides: str
) -> list[dict]:
    """50 seeded 2 s trials with moving mechanisms (Section V.C) near the guides' junction."""
    return _junction(junction_region, uneven_guides, tank=False)


@pytest.fixture(scope="module")
def moving_tank_motion(
    junction_region: tuple[float, float, float, float], uneven_guides: str
) -> list[dict]:
    """The same 50 starts with ``energy_tank=True``."""
    return _junction(junction_region, uneven_guides, tank=True)


def _rising(trials: list[dict], storage: str = "full") -> list[int]:
    return [t["index"] for t in trials if t["candidates"][storage]["violation"]]


def test_fixed_mechanisms_no_rise_of_storage(frozen_motion: list[dict]) -> None:
    # Section V.A: with fixed mechanisms and the spline guides' equal, isotropic tubes, H
    # never rises beyond the integration tolerance. (With the learned guides' uneven
    # covariances it does, always with D > 0: see the README's stability section.)
    bad = _rising(frozen_motion)
    assert not bad, f"H rose beyond tolerance in trials {bad}"


def test_each_trial_ends_on_one_guide(frozen_motion: list[dict]) -> None:
    ends = [t["converged"] for t in frozen_motion]
    assert "none" not in ends, ends
    assert {"upper", "lower"} <= set(ends), "starts on both sides must reach both guides"


def test_moving_mechanisms_rises_come_with_positive_D(moving_motion: list[dict]) -> None:
    # Section V.C claims what V.A does. Measured near the junction: H rises in some trials,
    # and at every rising step D of eq. (14), from the applied weights' change, is > 0 and
    # accounts for the whole rise (ΔH − D h within the tolerance).
    rising = _rising(moving_motion)
    assert rising, "the check needs trials in which H rises"
    for t in moving_motion:
        full = t["candidates"]["full"]
        assert full["rises_without_positive_D"] == 0, (t["index"], full["rises"][:3])
        assert full["rises_beyond_D"] == 0, (t["index"], full["rises"][:3])
    summary = st.summarize(moving_motion, NAMES)
    assert summary["rises_without_positive_D"] == 0
    assert summary["rises_by_storage"]["full"] == len(rising)


def test_moving_mechanisms_with_tank_no_rise_of_storage_plus_tank(
    moving_motion: list[dict], moving_tank_motion: list[dict]
) -> None:
    # The same starts: without the tank H rises (previous test), with it H + T never does,
    # and the env's own weight-change energy is the recorded weights' finite difference.
    assert _rising(moving_motion), "the check needs starts whose H rises without the tank"
    bad = _rising(moving_tank_motion)
    assert not bad, f"H + T rose beyond tolerance in trials {bad}"
    for t in moving_tank_motion:
        assert t["tank_weight_energy_mismatch"] < 1e-12, t["index"]
        assert t["earned_tank_violating_steps"] == 0, t["index"]


def test_integration_residual_within_tolerance(
    frozen_motion: list[dict], moving_motion: list[dict], moving_tank_motion: list[dict]
) -> None:
    # ΔH − D − h Ḣ, Ḣ from the state (friction, motor torque, guide springs, rotational
    # spring, posture spring), stays inside the tolerance h² ω_max² |H| on every step.
    for rows in (frozen_motion, moving_motion, moving_tank_motion):
        worst = max(rows, key=lambda t: t["integration_residual_ratio"])
        assert worst["integration_residual_ratio"] < 1.0, (
            worst["index"], worst["integration_residual_ratio"])  # fmt: skip


def test_probability_of_guide_moved_toward_increases_eq25(spline_surface: st.GuideSurface) -> None:
    # Frozen carts (eq. 24-25): Δp_1 has the sign of ẋ_rᵀ(Σ_1⁻¹ε_1 − Σ_2⁻¹ε_2), i.e. of
    # the motion toward cart 1. Measured on unsaturated steps: agreement 0.96-1.0 (the
    # misses are steps where the predicted ṗ_1 crosses zero within the 2 ms step).
    u0, u1, z0, z1 = spline_surface.bounds
    cfg = st.TrialConfig(seconds=0.6, guides="spline", frozen_phases=True, qvel_scale=0.3,
                         region=(u0 + 0.35 * (u1 - u0), u0 + 0.55 * (u1 - u0), 0.33, 0.39))  # fmt: skip
    rows = st.run_trials(st.make_specs(6, 5, cfg), workers=1)
    informative = [t for t in rows if t["informative_steps"] > 0]
    assert informative, "no trial had unsaturated two-guide steps"
    for t in informative:
        assert t["eq25_agreement"] >= 0.95, (t["index"], t["eq25_agreement"])


@pytest.mark.parametrize("tank", [False, True])
def test_info_energies_match_independent_recomputation(tank: bool) -> None:
    cfg = st.TrialConfig(seconds=0.2, qvel_scale=0.3, energy_tank=tank)
    tr, consts, _ = st.record_trial(st.make_specs(1, 9, cfg)[0])
    np.testing.assert_allclose(tr.V, st.independent_lyapunov(tr, consts.k), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(tr.H, st.independent_storage(tr, consts), rtol=1e-10, atol=1e-12)
    assert tr.V.max() > 1e-3, "the check needs a trial with energy"
    assert (tr.H - tr.V).max() > 1e-4, "the check needs energy in the rotational spring"
    if tank:
        assert tr.T[0] == pytest.approx(1.0) and np.all(tr.T > 0.0)
    else:
        assert np.all(tr.T == 0.0)


def test_summary_json_round_trip_and_required_keys(tmp_path: Path) -> None:
    rows = st.run_trials(st.make_specs(2, 0, st.TrialConfig(seconds=0.1)), workers=1)
    summary = {"format_version": st.FORMAT_VERSION, **st.summarize(rows, NAMES, "paper")}
    path = st.write_json_atomic(tmp_path / "stability.json", summary)
    back = st.load_results(path)
    assert back == json.loads(json.dumps(summary))
    for key in st.REQUIRED_KEYS:
        assert key in back
    assert sum(back["converged"].values()) == back["trials"] == 2
    assert set(back["converged"]) == {"upper", "lower", "none"}
    assert back["storage"] == "paper"
    assert set(back["rises_by_storage"]) == set(st.CANDIDATES) == {"paper", "full"}
    assert back["lyapunov_violations"] == back["candidates"]["paper"]["lyapunov_violations"]
    (tmp_path / "bad.json").write_text(json.dumps({"format_version": 99}))
    with pytest.raises(ValueError, match="format_version"):
        st.load_results(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="storage"):
        st.summarize(rows, NAMES, "bogus")


def test_cli_writes_json_with_flags_recorded(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _cli("--trials", "2", "--seconds", "0.1", "--workers", "1", "--traces", "1",
                "--storage", "paper", "--frozen", "--energy-tank", "--out", str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data = st.load_results(out / "stability.json")
    assert data["storage"] == "paper"
    assert set(data["rises_by_storage"]) == {"paper", "full"}
    params = data["parameters"]
    assert params["frozen"] and params["energy_tank"] and params["storage"] == "paper"
    assert params["trial_config"]["frozen_phases"] and params["trial_config"]["energy_tank"]
    assert all(t["T0"] == pytest.approx(1.0) for t in data["per_trial"])
    assert {"basin.png", "lyapunov.png"} <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("flags", [["--trials", "0"], ["--seconds", "-1"], ["--workers", "0"],
                                   ["--kb-sweep", "50,x"], ["--storage", "bogus"]])  # fmt: skip
def test_bad_cli_flags_fail_before_work(flags: list[str], tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _cli(*flags, "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and f"error: argument {flags[0]}" in errors[0], proc.stderr
    assert not out.exists()


def test_make_specs_rejects_zero_trials() -> None:
    with pytest.raises(ValueError, match="trials"):
        st.make_specs(0, 0, st.TrialConfig())
