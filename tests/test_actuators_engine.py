"""Tests of the actuators in the closed loop (issue 11): the allocation at each sample, the
propellers' thrust and angle as RK4 states, the logged channels and the per-run metrics,
the engine against the NumPy reference, determinism, and bad input through the CLI."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
import pytest

from conftest import PLANT, YANG2019
from stratoship.actuators import (
    ActuatorLayout,
    Fin,
    FixedPropeller,
    VectoredPropeller,
    haps20_layout,
    haps20_params,
)
from stratoship.actuators.allocation import mean_angles
from stratoship.actuators.dynamics import lag_rate_step
from stratoship.actuators.power import DAY_S, J_PER_KWH
from stratoship.control import SMC
from stratoship.disturbances import Disturbance
from stratoship.engine import CHANNELS, LANES, Status, Trajectories, run_batch, start_batch
from stratoship.engine.batch import _actuation
from stratoship.engine.config import ACTUATOR_METRICS, BatchArrays, actuator_channels
from stratoship.model.aero import DefaultAero
from stratoship.reference import simulate_reference
from stratoship.scenario import Scenario, ScenarioError, scenario_preset

FloatArray = npt.NDArray[np.float64]

HAPS = haps20_params()
#: The haps20 airship holding a station 300 m away, its target turned by 0.3 rad.
HAPS_RUN: dict[str, Any] = {
    "nominal": HAPS,
    "aero": DefaultAero(),
    "disturbance": Disturbance(),
    "eta0": (0.0, 0.0, 0.0),
    "nu0": (2.0, 0.5, 0.0),
    "eta_d": (300.0, -200.0, 0.3),
    "rho": 0.08891,
    "duration": 20.0,
    "dt": 0.01,
}
#: Gentle SMC gains for the 9-tonne haps20 (the paper's ask for meganewtons).
GENTLE = SMC(alpha=(0.02, 0.02, 0.05), rho=(0.005, 0.005, 0.02), gamma=(0.002, 0.002, 2e-4),
             boundary_layer=(0.5, 0.5, 0.05))  # fmt: skip


def _generous(time_constant: float) -> ActuatorLayout:
    """Four reversible fixed propellers far beyond the paper's demand, with a fast lag: two
    along x at the sides (X, N), two along y at bow and stern (Y, N). (Vectored ones would
    swing through their range each time the paper's chattering demand flips direction.)"""
    common = {"T_max": 1e12, "T_min": -1e12, "time_constant": time_constant,
              "rate_limit": 1e16, "diameter": 6.5, "efficiency": 0.8}  # fmt: skip
    props = (FixedPropeller("port", 0.0, -25.0, **common),
             FixedPropeller("starboard", 0.0, 25.0, **common),
             FixedPropeller("bow", 60.0, 0.0, angle=math.pi / 2, **common),
             FixedPropeller("stern", -60.0, 0.0, angle=math.pi / 2, **common))  # fmt: skip
    return ActuatorLayout(props, name="generous")


def _col(out: BatchArrays, name: str) -> int:
    return out.channels.index(name)


def _series(out: BatchArrays, name: str, run: int = 0) -> FloatArray:
    return out.trajectories[run][:, _col(out, name)]


def _act_metrics(out: BatchArrays, run: int = 0) -> dict[str, float]:
    assert out.actuator_metrics is not None
    return dict(zip(ACTUATOR_METRICS, map(float, out.actuator_metrics[run]), strict=True))


# ----------------------------------------------------------------------------- plumbing


def test_no_layout_passes_the_types_of_a_layout() -> None:
    """One compiled core serves both: the placeholders have the numba types of a layout."""
    assert numba.typeof(_actuation(None)) == numba.typeof(_actuation(haps20_layout()))
    fins = ActuatorLayout(fins=(Fin("rudder", -50.0, 60.0, 2.5, 0.35),))
    assert numba.typeof(_actuation(None)) == numba.typeof(_actuation(fins))


def test_without_actuators_the_outputs_keep_their_shape() -> None:
    out = run_batch(plant=[PLANT], controller=SMC(), **{**YANG2019, "duration": 1.0})
    assert out.channels == CHANNELS
    assert out.trajectories.shape[2] == len(CHANNELS)
    assert out.actuator_metrics is None


# ----------------------------------------------------------------------------- physics


def test_a_generous_layout_approaches_the_unlimited_run() -> None:
    """The delivered force follows the demand and the run tends to the tau_max one as the
    actuators' time constant shrinks (first order in it)."""
    law = SMC(boundary_layer=(0.5, 0.5, 0.01))
    kwargs = {**YANG2019, "duration": 20.0}
    base = run_batch(plant=[PLANT], controller=law, **kwargs)
    gaps = []
    for tc in (0.04, 0.02, 0.01):
        out = run_batch(plant=[PLANT], controller=law, actuators=_generous(tc), **kwargs)
        assert out.status[0] == Status.OK
        a, b = out.trajectories[0], base.trajectories[0]
        gaps.append(float(np.max(np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1]))))
        assert _act_metrics(out)["saturated_fraction"] == 0.0
        # the force delivered is the demand lagged: its mean over the run is the demand's
        for ax in ("u", "v", "r"):
            dem = _series(out, f"tau_cmd_{ax}")
            got = _series(out, f"tau_{ax}")
            assert abs(np.mean(got) - np.mean(dem)) < 0.02 * np.max(np.abs(dem)), (tc, ax)
        res = np.abs(
            out.trajectories[0][:, _col(out, "alloc_res_u") : _col(out, "alloc_res_r") + 1]
        )
        assert res.max() < 1e-6 * np.abs(_series(out, "tau_cmd_r")).max()
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 0.6 * gaps[1]  # about halved with the time constant
    assert gaps[2] < 1.0  # m, over a 1.9 km manoeuvre


def _mirrored() -> ActuatorLayout:
    """Two side propellers swivelling on mirrored half ranges, starting sideways (at their
    range's centre): a demand straight ahead keeps their forces symmetric, so the commands
    stay constant and the step responses are the exact ones."""
    common = {"T_max": 1000.0, "time_constant": 1.48, "rate_limit": 101.0, "diameter": 6.5,
              "efficiency": 0.765, "slew_rate": 0.168, "angle_time_constant": 0.5}  # fmt: skip
    return ActuatorLayout((
        VectoredPropeller("left", 0.0, -25.4, angle_min=0.0, angle_max=math.pi, **common),
        VectoredPropeller("right", 0.0, 25.4, angle_min=-math.pi, angle_max=0.0, **common),
    ))  # fmt: skip


@pytest.fixture(scope="module")
def step_run() -> BatchArrays:
    """haps20 asked to fly 5 km straight ahead from rest: more than the propellers give.

    The SMC has boundary layers: without, its switching term answers the allocation's
    rounding (1e-8 rad of asymmetry) with a full yaw demand, which the allocation then
    serves by turning a propeller round (correctly, but no longer a step response)."""
    kwargs = {**HAPS_RUN, "eta_d": (5000.0, 0.0, 0.0), "nu0": (0.0, 0.0, 0.0),
              "duration": 30.0}  # fmt: skip
    law = SMC(boundary_layer=(0.5, 0.5, 0.05))
    return run_batch(plant=[HAPS], controller=law, actuators=_mirrored(), **kwargs)


def test_thrust_lag_and_slew_step_responses_in_a_closed_loop_run(step_run: BatchArrays) -> None:
    out = step_run
    assert out.status[0] == Status.OK
    t = out.t
    for name, a0 in (("left", math.pi / 2), ("right", -math.pi / 2)):
        # the commands: full thrust straight ahead (to the saturated allocation's rounding:
        # its multipliers are gamma = 1e6 times residuals of ~1e3, and the optimum on the
        # sectors' radial edges comes out within a few ulps of 1e9, 0.6-1.5e-7 rad here
        # against NumPy's reference's 0.6e-7 on the same demands)
        np.testing.assert_allclose(_series(out, f"thrust_cmd_{name}"), 1000.0, rtol=1e-7)
        np.testing.assert_allclose(_series(out, f"angle_cmd_{name}"), 0.0, atol=3e-7)
        # (A1) from rest: the ramp at 101 N/s, then the lag of 1.48 s (exact solution)
        exact_T = np.array([lag_rate_step([0.0], [1000.0], float(s), 1.48, 101.0)[0] for s in t])
        np.testing.assert_allclose(_series(out, f"thrust_{name}"), exact_T, rtol=0, atol=1e-4)
        # (A2) from the range's centre to 0 at 0.168 rad/s, then the servo's 0.5 s lag
        exact_a = np.array([lag_rate_step([a0], [0.0], float(s), 0.5, 0.168)[0] for s in t])
        np.testing.assert_allclose(_series(out, f"angle_{name}"), exact_a, rtol=0, atol=1e-7)
        rate = np.diff(_series(out, f"thrust_{name}")) / np.diff(t)
        assert rate.max() <= 101.0 * (1 + 1e-9)
        assert abs(rate[:100].mean() - 101.0) < 1e-6  # on the rate limit at first
    # symmetric: no side force, no yaw moment delivered
    assert np.max(np.abs(_series(out, "tau_v"))) < 1e-3  # N, of 2 kN
    assert np.max(np.abs(_series(out, "tau_r"))) < 1e-1  # N m, of 50 kN m


def test_saturation_is_reported_when_the_demand_exceeds_the_layout(step_run: BatchArrays) -> None:
    out = step_run
    np.testing.assert_array_equal(_series(out, "saturated"), 1.0)
    assert _act_metrics(out)["saturated_fraction"] == 1.0
    res_u = _series(out, "alloc_res_u")
    dem_u = _series(out, "tau_cmd_u")
    # the rate-aware allocation: 2 kN in all, along the angles the propellers hold over
    # each sample while they swivel from sideways to straight ahead
    a = _series(out, "angle_left")
    n = a.shape[0]
    held = mean_angles(a, np.zeros(n), 0.01, np.full(n, 0.5), np.full(n, 0.168))
    np.testing.assert_allclose(res_u, dem_u - 2000.0 * np.cos(held), rtol=1e-9, atol=1e-3)
    assert np.cos(held[0]) < 0.01
    assert np.cos(held[-1]) > 0.999
    assert np.all(res_u > 0.0)
    m = _act_metrics(out)
    peak = max(np.max(_series(out, "thrust_left")), np.max(_series(out, "thrust_right")))
    assert m["peak_thrust_fraction"] == pytest.approx(float(peak) / 1000.0, rel=1e-15)
    # and a demand within the layout is saturated only while the propellers first swivel
    # from their centres (the left one through 1.9 rad at 0.168 rad/s: 11.5 s, and the
    # others to follow the turning demand: 15.9 s), then met
    ok = run_batch(plant=[HAPS], controller=GENTLE, actuators=haps20_layout(), **HAPS_RUN)
    sat = _series(ok, "saturated")
    assert 0.0 < _act_metrics(ok)["saturated_fraction"] < 0.75
    late = ok.t >= 17.0
    assert np.all(sat[late] == 0.0)
    assert np.all(sat[ok.t < 1.0] == 1.0)
    for ax in ("u", "v", "r"):
        dem = _series(ok, f"tau_cmd_{ax}")[late]
        assert np.max(np.abs(_series(ok, f"alloc_res_{ax}")[late])) < 1e-9 * np.max(np.abs(dem))


def test_energy_is_the_integral_of_the_logged_power(step_run: BatchArrays) -> None:
    out = step_run
    t = out.t
    P = _series(out, "power")
    assert np.all(P >= 0.0)
    assert P[0] == 0.0
    assert P[-1] > 1e4
    energy = float(np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(t)))  # J, trapezoidal
    m = _act_metrics(out)
    assert m["energy_kwh"] == pytest.approx(energy / J_PER_KWH, rel=1e-12)
    assert m["energy_per_day_kwh"] == pytest.approx(
        energy / (t[-1] - t[0]) * DAY_S / J_PER_KWH, rel=1e-12
    )
    assert m["peak_power_kw"] == pytest.approx(float(P.max()) / 1000.0, rel=1e-15)


# ----------------------------------------------------------------------------- reference


#: (haps20 is saturated while its propellers first swivel, for about 16 s: there the
#: allocation's solves run at condition numbers near gamma, hence 1e-8)
REF_CASES: list[tuple[str, ActuatorLayout, dict[str, Any], float]] = [
    ("haps20", haps20_layout(), {}, 1e-8),
    ("haps20-wind-substeps", haps20_layout(), {"wind": (3.0, -2.0), "substeps": 2}, 1e-8),
    ("fixed-and-fin", ActuatorLayout(
        (FixedPropeller("port", 0.0, -25.0, T_max=800.0, time_constant=1.0, rate_limit=200.0,
                        diameter=6.0, efficiency=0.75),
         FixedPropeller("starboard", 0.0, 25.0, T_max=800.0, time_constant=1.0,
                        rate_limit=200.0, diameter=6.0, efficiency=0.75, T_min=-400.0)),
        (Fin("rudder", -55.0, 60.0, 2.5, 0.35),)), {"wind": (4.0, 1.0)}, 1e-9),
    ("haps20-saturated", haps20_layout(), {"eta_d": (3000.0, 1500.0, 1.0)}, 1e-5),
]  # fmt: skip


@pytest.mark.parametrize(("name", "layout", "extra", "tol"), REF_CASES,
                         ids=[c[0] for c in REF_CASES])  # fmt: skip
def test_engine_matches_the_reference(
    name: str, layout: ActuatorLayout, extra: dict[str, Any], tol: float
) -> None:
    """Every channel within ``tol`` of its range (the saturated case's allocation solves
    run at condition numbers near the allocator's gamma, docs/actuators.md)."""
    law = SMC() if name == "haps20-saturated" else GENTLE
    kwargs = {**HAPS_RUN, **extra}
    out = run_batch(plant=[HAPS], controller=law, actuators=layout, **kwargs)
    ref = simulate_reference(plant=HAPS, controller=law, actuators=layout, **kwargs)
    assert out.status[0] == ref.status == Status.OK
    assert out.channels == ref.channels
    a, b = out.trajectories[0], ref.trajectory
    assert a.shape == b.shape
    scale = np.abs(b).max(axis=0) + 1e-300
    for ax in ("u", "v", "r"):  # a residual (zero when exact) on the scale of its demand
        scale[out.channels.index(f"alloc_res_{ax}")] = scale[out.channels.index(f"tau_cmd_{ax}")]
    error = (np.abs(a - b) / scale).max(axis=0)
    worst = {out.channels[i]: float(error[i]) for i in np.argsort(error)[-3:]}
    assert error.max() < tol, worst
    assert ref.actuator_metrics is not None
    for key, value in _act_metrics(out).items():
        assert value == pytest.approx(ref.actuator_metrics[key], rel=max(tol, 1e-12)), key
    if name == "haps20-saturated":
        assert _act_metrics(out)["saturated_fraction"] > 0.0
    if name == "fixed-and-fin":
        assert np.max(np.abs(_series(out, "delta_rudder"))) > 0.01  # the fin is used


# ----------------------------------------------------------------------------- determinism


def test_a_run_alone_has_the_bits_of_the_same_run_in_a_batch() -> None:
    """17 runs: a lane group of 16 and one alone; each run's trajectory and metrics equal
    those of the run alone, bit for bit, and so does a batch advanced in pieces."""
    rng = np.random.default_rng(11)
    plants = [HAPS.perturbed(rng, 0.15) for _ in range(LANES + 1)]
    kwargs = {**HAPS_RUN, "duration": 10.0, "wind": (2.0, 1.0)}
    batch = run_batch(plant=plants, controller=GENTLE, actuators=haps20_layout(), **kwargs)
    pieces = start_batch(plant=plants, controller=GENTLE, actuators=haps20_layout(), **kwargs)
    pieces = pieces.advance(333).advance(1).advance().result()
    for i in (0, 7, LANES - 1, LANES):
        alone = run_batch(plant=[plants[i]], controller=GENTLE, actuators=haps20_layout(),
                          **kwargs)  # fmt: skip
        np.testing.assert_array_equal(batch.trajectories[i], alone.trajectories[0])
        np.testing.assert_array_equal(batch.metrics[i], alone.metrics[0])
        assert batch.actuator_metrics is not None
        assert alone.actuator_metrics is not None
        np.testing.assert_array_equal(batch.actuator_metrics[i], alone.actuator_metrics[0])
        np.testing.assert_array_equal(pieces.trajectories[i], batch.trajectories[i])
    assert pieces.actuator_metrics is not None
    assert batch.actuator_metrics is not None
    np.testing.assert_array_equal(pieces.actuator_metrics, batch.actuator_metrics)
    decimated = run_batch(plant=plants[:1], controller=GENTLE, actuators=haps20_layout(),
                          save=Trajectories(every=7), **kwargs)  # fmt: skip
    np.testing.assert_array_equal(decimated.trajectories[0], batch.trajectories[0][::7])


# ----------------------------------------------------------------------------- scenario, CLI


def _haps_scenario(**actuators: Any) -> dict[str, Any]:
    data = scenario_preset("yang2019").to_dict()
    data["name"] = "haps-test"
    data["simulation"]["duration"] = 5.0
    data["initial"] = {"eta": [0.0, 0.0, 0.0], "nu": [2.0, 0.5, 0.0]}
    data["target"] = {"eta": [300.0, -200.0, 0.3]}
    data["actuators"].update(haps20_layout().to_dict(), **actuators)
    return data


def test_the_actuators_section_round_trips() -> None:
    sc = Scenario.from_dict(_haps_scenario())
    assert sc.actuators == haps20_layout()
    again = Scenario.from_toml(sc.to_toml())
    assert again.actuators == sc.actuators
    assert again.to_dict() == sc.to_dict()
    plain = scenario_preset("yang2019")
    assert plain.actuators is None
    assert plain.to_dict()["actuators"] == {"tau_max": [math.inf] * 3}


def _write(path: Path, data: dict[str, Any]) -> Path:
    import tomli_w

    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "stratoship", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600, check=False)  # fmt: skip


def _bad(data: dict[str, Any], where: str, **change: Any) -> dict[str, Any]:
    out = copy.deepcopy(data)
    props = out["actuators"]["propeller"]
    if where == "all":
        for p in props:
            p.update(change)
    else:
        props[int(where)].update(change)
    return out


BAD: dict[str, tuple[str, dict[str, Any], tuple[str, ...]]] = {
    "no-yaw-moment": ("all", {"x": 0.0, "y": 0.0}, ("yaw moment",)),
    "negative-T_max": ("1", {"T_max": -5.0}, ("T_max", "-5.0")),
    "angle-out-of-range": ("2", {"angle_max": 4.0}, ("angle_max", "4.0")),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_actuator_input_exits_2_with_one_line(case: str, tmp_path: Path) -> None:
    where, change, words = BAD[case]
    data = _bad(_haps_scenario(), where, **change)
    path = _write(tmp_path / "bad.toml", data)
    with pytest.raises(ScenarioError) as info:
        Scenario.from_file(path)
    for word in words:
        assert word in str(info.value)
    proc = _cli(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("stratoship: error: "), proc.stderr
    for word in words:
        assert word in lines[0]
    assert not (tmp_path / "out").exists()


def test_simulate_writes_the_actuator_channels_and_metrics(tmp_path: Path) -> None:
    path = _write(tmp_path / "haps.toml", _haps_scenario())
    proc = _cli(["simulate", "--scenario", str(path), "--controller", "smc", "--runs", "2",
                 "--out", str(tmp_path / "out")], tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    header = (tmp_path / "out" / "trajectory.csv").read_text().splitlines()[0].split(",")
    names = ("left", "right", "stern")
    assert header == ["t", *CHANNELS, *actuator_channels(names, ())]
    record = json.loads((tmp_path / "out" / "metrics.json").read_text())
    for key in ACTUATOR_METRICS:
        assert key in record
    runs = (tmp_path / "out" / "runs.csv").read_text().splitlines()[0].split(",")
    assert all(key in runs for key in ACTUATOR_METRICS)
