"""Tests of the compiled closed loop: against the NumPy reference path, determinism, failure
isolation inside a batch and the online metrics on hand-checkable cases."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from conftest import COL, NOMINAL, PLANT, RHO_20KM, YANG2019, first_sign_difference
from stratoship.control import FLSFTSMC, NTSMC, SMC, Controller, FuzzyApproximator, NoControl
from stratoship.disturbances import Disturbance
from stratoship.engine import (
    CHANNELS,
    LANES,
    METRIC_NAMES,
    BatchArrays,
    Limits,
    MetricsOnly,
    Status,
    Trajectories,
    run_batch,
)
from stratoship.model.aero import DefaultAero, NoAero
from stratoship.params import AirshipParams
from stratoship.reference import simulate_reference
from stratoship.scenario import scenario_preset

FloatArray = npt.NDArray[np.float64]


def _metrics(out: BatchArrays, run: int = 0) -> dict[str, float]:
    return dict(zip(METRIC_NAMES, (float(v) for v in out.metrics[run]), strict=True))


# ----------------------------------------------------------------------------- reference path


CASES: list[tuple[str, Controller, dict[str, Any]]] = [
    ("smc", SMC(), {}),
    ("ntsmc", NTSMC(), {}),
    ("ntsmc-7-5", NTSMC(p=7, q=5), {"duration": 10.0}),  # the libm pow path (q != 3)
    ("fls-ftsmc", FLSFTSMC(), {}),
    # wind, substeps, actuator limits, a boundary layer and the paper-literal inertia
    (
        "smc-wind-limits",
        SMC(boundary_layer=(0.5, 0.5, 0.01)),
        {"wind": (3.0, -2.0), "substeps": 3, "limits": Limits(tau_max=(2e5, 2e5, 5e6))},
    ),
    ("fls-identity", FLSFTSMC(inertia="identity", fls=FuzzyApproximator(n_rules=8)),
     {"duration": 10.0, "substeps": 2}),
    ("open-loop", NoControl(), {"wind": (1.0, 2.0)}),
]  # fmt: skip


@pytest.mark.parametrize(("name", "controller", "extra"), CASES, ids=[c[0] for c in CASES])
def test_compiled_engine_matches_the_reference_path(
    name: str, controller: Controller, extra: dict[str, Any]
) -> None:
    """Every channel agrees to 1e-9 of its range over the run (measured <= 1e-13).

    A chattering law could amplify round-off if sign(s) flipped differently in the two
    paths; the comparison then stops at the first flip (none occurred when measured).
    """
    kwargs = {**YANG2019, **extra}
    compiled = run_batch(plant=[PLANT], controller=controller, **kwargs)
    reference = simulate_reference(plant=PLANT, controller=controller, **kwargs)
    assert compiled.status[0] == reference.status == Status.OK
    np.testing.assert_array_equal(compiled.t, reference.t)
    a = compiled.trajectories[0]
    b = reference.trajectory
    assert a.shape == b.shape
    n = first_sign_difference(a, b)
    assert n > 0.5 * a.shape[0], f"sign(s) differs from sample {n} of {a.shape[0]}"
    scale = np.abs(b[:n]).max(axis=0) + 1e-300
    error = (np.abs(a[:n] - b[:n]) / scale).max(axis=0)
    worst = {CHANNELS[i]: float(error[i]) for i in np.argsort(error)[-3:]}
    assert error.max() < 1e-9, worst
    if "limits" in extra:  # the actuator limits are really exercised
        tau = b[:, [COL["tau_u"], COL["tau_v"], COL["tau_r"]]]
        assert np.any(np.abs(tau) == np.array(extra["limits"].tau_max), axis=0).all()


def test_reference_and_engine_decimate_and_stop_the_same_way() -> None:
    """save=Trajectories(every=7) and a divergence midway: same rows, same NaN tail."""
    # NTSMC passes 20 m/s after about 5 s of the yang2019 manoeuvre
    kwargs = {**YANG2019, "duration": 10.0, "save": Trajectories(every=7),
              "limits": Limits(max_speed=20.0)}  # fmt: skip
    compiled = run_batch(plant=[PLANT], controller=NTSMC(), **kwargs)
    reference = simulate_reference(plant=PLANT, controller=NTSMC(), **kwargs)
    assert compiled.status[0] == reference.status == Status.DIVERGED
    assert compiled.steps[0] == reference.steps
    assert 0 < reference.steps < 1000
    a = compiled.trajectories[0]
    b = reference.trajectory
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    finite = ~np.isnan(b)
    np.testing.assert_allclose(a[finite], b[finite], rtol=1e-9, atol=1e-9)
    empty = run_batch(plant=[PLANT], controller=SMC(), **{**YANG2019, "save": MetricsOnly()})
    assert empty.trajectories.shape == (1, 0, len(CHANNELS))
    assert empty.t.shape == (0,)


# ----------------------------------------------------------------------------- determinism


def _plants(n: int) -> list[AirshipParams]:
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(7).spawn(n)]
    return [NOMINAL.perturbed(rng, 0.15) for rng in rngs]


def _assert_same(a: BatchArrays, i: int, b: BatchArrays, j: int) -> None:
    assert np.array_equal(a.trajectories[i], b.trajectories[j], equal_nan=True)
    assert np.array_equal(a.metrics[i], b.metrics[j], equal_nan=True)
    assert a.status[i] == b.status[j]
    assert a.steps[i] == b.steps[j]


@pytest.mark.parametrize("controller", [FLSFTSMC(), SMC()], ids=["fls-ftsmc", "smc"])
def test_bitwise_determinism_and_batch_independence(controller: Controller) -> None:
    plants = _plants(5)
    first = run_batch(plant=plants, controller=controller, **YANG2019)
    again = run_batch(plant=plants, controller=controller, **YANG2019)
    for i in range(5):
        _assert_same(first, i, again, i)
    # run i of a batch of 5 == a batch of 1 with run i's parameters == a batch of 3
    for i in range(5):
        alone = run_batch(plant=[plants[i]], controller=controller, **YANG2019)
        _assert_same(first, i, alone, 0)
    middle = run_batch(plant=plants[1:4], controller=controller, **YANG2019)
    for j in range(3):
        _assert_same(first, j + 1, middle, j)
    # the runs really differ (the FLS weights are per run, not shared)
    assert not np.array_equal(first.trajectories[0], first.trajectories[1])


@pytest.mark.parametrize(
    ("controller", "aero", "substeps"),
    [
        (NoControl(), DefaultAero(), 1),
        (SMC(), DefaultAero(), 1),
        (NTSMC(), DefaultAero(), 2),
        (FLSFTSMC(), DefaultAero(), 1),
        (FLSFTSMC(fls=FuzzyApproximator(n_rules=5)), NoAero(), 1),
    ],
    ids=["none", "smc", "ntsmc-substeps", "fls-ftsmc", "fls-5-rules-no-aero"],
)
def test_a_run_in_a_lane_group_has_the_bits_of_the_run_alone(
    controller: Controller, aero: Any, substeps: int
) -> None:
    """A batch of two lane groups and three leftover runs against each run alone.

    Every run has its own target and initial velocity; run 5 diverges inside its group
    (a lane that stops while its neighbours go on); the actuator limits are on.
    """
    n = 2 * LANES + 3  # two groups and three runs alone
    plants = _plants(n)
    rng = np.random.default_rng(3)
    eta_d = np.array(YANG2019["eta_d"]) + rng.uniform(-200.0, 200.0, (n, 3)) * [1, 1, 0.001]
    nu0 = np.array(YANG2019["nu0"]) + rng.uniform(-1.0, 1.0, (n, 3)) * [1, 1, 0.001]
    nu0[5] = (1e6, 0.0, 0.0)
    kwargs = {
        **YANG2019, "aero": aero, "duration": 10.0, "substeps": substeps,
        "save": Trajectories(every=7), "limits": Limits(tau_max=(500.0, 500.0, 5e4)),
    }  # fmt: skip
    batch = run_batch(plant=plants, controller=controller, **{**kwargs, "eta_d": eta_d, "nu0": nu0})
    assert batch.status[5] == Status.DIVERGED
    assert np.all(batch.status[np.arange(n) != 5] == Status.OK)
    for i in (0, 5, 6, LANES + 1, n - 1):
        alone = run_batch(plant=[plants[i]], controller=controller,
                          **{**kwargs, "eta_d": eta_d[i], "nu0": nu0[i]})  # fmt: skip
        _assert_same(batch, i, alone, 0)


def test_read_only_inputs_give_the_same_bits() -> None:
    """A read-only array is another numba type; the engine copies, so one kernel runs both."""
    plants = np.array([p.to_array() for p in _plants(2)])
    eta_d = np.array([[0.0, 0.0, 0.0], [10.0, -5.0, 0.1]])
    kwargs = {**YANG2019, "duration": 5.0}
    writable = run_batch(plant=plants, controller=FLSFTSMC(), **{**kwargs, "eta_d": eta_d})
    plants.flags.writeable = False
    eta_d.flags.writeable = False
    frozen = run_batch(plant=plants, controller=FLSFTSMC(), **{**kwargs, "eta_d": eta_d})
    for i in range(2):
        _assert_same(writable, i, frozen, i)


def test_a_failing_run_never_stops_the_batch() -> None:
    """Absurd velocity (DIVERGED) and a vanishing yaw inertia (NON_FINITE) in one batch."""
    base = NOMINAL.to_array()
    plants = np.array([base, base, base, PLANT.to_array()])
    plants[2, 3] = 1e-300  # I_z: r_dot = N_r / 1e-300 overflows
    plants[2, 4] = 0.0  # I_r
    nu0 = np.array([[8.0, 3.0, 0.0], [1e6, 0.0, 0.0], [8.0, 3.0, 0.0], [8.0, 3.0, 0.0]])
    kwargs = {**YANG2019, "nu0": nu0}
    out = run_batch(plant=plants, controller=SMC(), **kwargs)
    assert out.status.tolist() == [Status.OK, Status.DIVERGED, Status.NON_FINITE, Status.OK]
    n_rows = out.trajectories.shape[1]
    assert out.steps.tolist() == [n_rows - 1, 0, 0, n_rows - 1]
    for i in (1, 2):
        traj = out.trajectories[i]
        assert np.all(np.isnan(traj[1:])), i  # NaN after the failed first step
        assert math.isnan(_metrics(out, i)["settling_time"])
    assert out.trajectories[1, 0, COL["u"]] == 1e6  # the initial row is still logged
    for i in (0, 3):
        alone = run_batch(plant=plants[i : i + 1], controller=SMC(),
                          **{**kwargs, "nu0": nu0[i]})  # fmt: skip
        _assert_same(out, i, alone, 0)
        assert np.all(np.isfinite(out.trajectories[i]))
    assert Status(out.status[1]).message.startswith("stopped")


# ----------------------------------------------------------------------------- online metrics


def _drift(
    eta0: tuple[float, float, float],
    nu0: tuple[float, float, float],
    eta_d: tuple[float, float, float],
    duration: float,
    dt: float,
) -> BatchArrays:
    """NoControl, no aerodynamics, no disturbance: a constant-velocity straight line."""
    return run_batch(
        plant=[NOMINAL], nominal=NOMINAL, controller=NoControl(), aero=NoAero(),
        disturbance=Disturbance(), eta0=eta0, nu0=nu0, eta_d=eta_d, rho=RHO_20KM,
        duration=duration, dt=dt,
    )  # fmt: skip


def test_metrics_of_a_constant_velocity_drift() -> None:
    """e_x = -200 + 2 t, e_y = -30, e_psi = -0.5 over T = 30 s, dt = 0.01.

    The kernel integrates with the left rectangle rule over the n samples t_0..t_(n-1), so
    for the linear e_x the error is exactly |slope| T dt / 2 (IAE) and the corresponding
    Euler-Maclaurin terms for ISE and ITAE; the constant axes are exact.
    """
    T, dt, u = 30.0, 0.01, 2.0
    out = _drift((0.0, 0.0, 0.0), (u, 0.0, 0.0), (200.0, 30.0, 0.5), T, dt)
    assert out.status[0] == Status.OK
    m = _metrics(out)
    traj = out.trajectories[0]
    np.testing.assert_allclose(traj[:, COL["x"]], u * out.t, rtol=1e-14, atol=1e-10)

    # IAE: integral of (200 - 2 t) over [0, T] = 200 T - T^2; rectangle rule adds u T dt / 2.
    iae_exact = 200.0 * T - T**2
    assert m["iae_x"] == pytest.approx(iae_exact + u * T * dt / 2.0, rel=1e-10)
    assert abs(m["iae_x"] - iae_exact) <= u * T * dt / 2.0 * (1 + 1e-9)
    assert m["iae_y"] == pytest.approx(30.0 * T, rel=1e-10)
    assert m["iae_psi"] == pytest.approx(0.5 * T, rel=1e-10)
    # ISE: integral of (200 - 2 t)^2 = (200^3 - 140^3) / 6; left sums overshoot a decreasing
    # integrand by at most dt (f(0) - f(T)) / 2 + O(dt^2).
    ise_exact = (200.0**3 - 140.0**3) / 6.0
    assert abs(m["ise_x"] - ise_exact) <= dt * (200.0**2 - 140.0**2) / 2.0 * 1.01
    assert m["ise_x"] > ise_exact
    assert m["ise_psi"] == pytest.approx(0.25 * T, rel=1e-10)
    # ITAE: integral of t (200 - 2 t) = 100 T^2 - 2 T^3 / 3; left sum of t f(t) is low by
    # dt (g(T) - g(0)) / 2 with g = t f(t), g(T) = 30 * 140.
    itae_exact = 100.0 * T**2 - 2.0 * T**3 / 3.0
    assert m["itae_x"] == pytest.approx(itae_exact - dt * (T * 140.0) / 2.0, rel=1e-6)
    assert m["itae_psi"] == pytest.approx(0.5 * T**2 / 2.0 - 0.5 * dt * T / 2.0, rel=1e-9)
    # no force, no chattering, constant speed, never settled, final errors
    for axis in ("u", "v", "r"):
        assert m[f"effort_{axis}"] == 0.0
        assert m[f"peak_tau_{axis}"] == 0.0
        assert m[f"chatter_tau_{axis}"] == 0.0
    for axis in ("x", "y", "psi"):
        assert m[f"chatter_a_{axis}"] == 0.0
    assert m["peak_speed"] == pytest.approx(u, rel=1e-14)
    assert math.isnan(m["settling_time"])
    assert m["final_e_x"] == pytest.approx(-140.0, rel=1e-12)
    assert m["final_e_y"] == pytest.approx(-30.0, rel=1e-12)
    assert m["final_e_psi"] == pytest.approx(-0.5, rel=1e-12)


def test_settling_and_zero_time_of_a_slow_drift_into_the_target() -> None:
    """e_x = -2 + 0.1 t: inside the 1 m tolerance from t = 10 s on, to the end (15 s)."""
    dt = 0.01
    # along the body x axis (a sideslip would turn the airship: the Munk moment)
    out = _drift((0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (2.0, 0.0, 0.0), 15.0, dt)
    m = _metrics(out)
    traj = out.trajectories[0]
    np.testing.assert_allclose(traj[:, COL["e_x"]], -2.0 + 0.1 * out.t, atol=1e-12)
    np.testing.assert_allclose(traj[:, COL["e_y"]], 0.0, atol=1e-12)
    assert abs(m["settling_time"] - 10.0) <= dt + 1e-9
    # NoControl has s = 0, which counts as on the surface from the first sample.
    assert m["reach_time_x"] == 0.0
    assert m["e_reach_x"] == pytest.approx(2.0)
    assert abs(m["zero_time_x"] - 10.0) <= dt + 1e-9
    assert m["zero_time_y"] == 0.0
    assert m["zero_time_psi"] == 0.0
    assert m["peak_speed"] == pytest.approx(0.1, rel=1e-14)


def test_reaching_time_metric_matches_the_logged_sliding_variable() -> None:
    """reach_time is the first sample where s has changed sign; e_reach is |e| there."""
    out = run_batch(plant=[PLANT], controller=NTSMC(), **YANG2019)
    m = _metrics(out)
    traj = out.trajectories[0]
    for axis in ("x", "y", "psi"):
        s = traj[:, COL[f"s_{axis}"]]
        flipped = np.nonzero(np.sign(s) != np.sign(s[0]))[0]
        if flipped.size == 0:
            assert math.isnan(m[f"reach_time_{axis}"])
            continue
        k = int(flipped[0])
        assert m[f"reach_time_{axis}"] == pytest.approx(out.t[k], abs=1e-12)
        assert m[f"e_reach_{axis}"] == abs(traj[k, COL[f"e_{axis}"]])


def test_run_batch_rejects_an_invalid_plant_row_by_index() -> None:
    sc = scenario_preset("yang2019")
    plants = np.tile(sc.params.to_array(), (3, 1))
    plants[2, 0] = -5.0  # negative mass in run 2
    with pytest.raises(ValueError, match=r"plant\[2\]: AirshipParams.m must be > 0, got -5.0"):
        run_batch(
            plant=plants, nominal=sc.params, controller=sc.law("smc"), aero=sc.aero,
            disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d, rho=sc.rho,
            duration=1.0, dt=0.01,
        )  # fmt: skip


def test_serial_kernel_equals_the_parallel_kernel_bitwise() -> None:
    sc = scenario_preset("yang2019")
    kwargs: dict[str, Any] = dict(
        plant=np.array([p for p in np.tile(sc.params.to_array(), (3, 1))]) * [[1.0], [1.1], [0.9]],
        nominal=sc.params, controller=sc.law("fls-ftsmc"), aero=sc.aero,
        disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d, rho=sc.rho,
        duration=5.0, dt=0.01,
    )  # fmt: skip
    a = run_batch(**kwargs, parallel=True)
    b = run_batch(**kwargs, parallel=False)
    np.testing.assert_array_equal(a.trajectories, b.trajectories)
    np.testing.assert_array_equal(a.metrics, b.metrics)
    np.testing.assert_array_equal(a.status, b.status)


def test_a_short_disturbance_table_is_kept_and_equals_a_new_one() -> None:
    from stratoship.disturbances import yang2019_disturbance
    from stratoship.engine import batch

    dist = yang2019_disturbance()
    kept = batch._disturbance_table(dist, 0.01, 30_000, 1)  # yang2019: 60,001 rows
    assert batch._disturbance_table(yang2019_disturbance(), 0.01, 30_000, 1) is kept
    np.testing.assert_array_equal(kept, batch._new_disturbance_table(dist, 0.01, 30_000, 1))
    assert kept[1, 1] == pytest.approx(0.2 * math.cos(math.pi / 100.0 * 0.005))
    # a long horizon is built each time (a day at dt 0.1 s would keep 41 MB)
    long = batch._disturbance_table(dist, 0.1, 864_000, 1)
    assert long.shape == (1_728_001, 3)
    assert batch._disturbance_table(dist, 0.1, 864_000, 1) is not long


def test_runs_alone_spread_over_the_threads_keep_their_bits() -> None:
    """Five runs alone (no lane group) of a station preset with propellers and turbulence:
    spread over the threads (each slice its own allocation workspace) or on this thread."""
    from stratoship.simulate import draw, simulate_draws

    sc = scenario_preset("station-calm").with_changes(duration=200.0)
    law = sc.law("pid")
    draws = draw(sc, seed=4, stop=5)
    spread = simulate_draws(sc, law, draws, save=Trajectories(every=10), parallel=True)
    serial = simulate_draws(sc, law, draws, save=Trajectories(every=10), parallel=False)
    assert spread.trajectories is not None
    assert serial.trajectories is not None
    assert np.array_equal(spread.trajectories, serial.trajectories, equal_nan=True)
    for name, values in serial.metrics.items():
        assert np.array_equal(spread.metrics[name], values, equal_nan=True), name


def test_simulate_keeps_the_scenario_output_interval_unless_told() -> None:
    """``simulate`` without ``save`` keeps the rows ``[output] every`` asks for (the
    station presets: one per 10 s), the rows of a full trajectory at those times."""
    from stratoship.simulate import simulate

    sc = scenario_preset("yang2019").with_changes(duration=2.0, output_every=0.5)
    assert sc.keep_every == round(0.5 / sc.dt)
    kept = simulate(sc, controller="smc", runs=2)
    full = simulate(sc, controller="smc", runs=2, save=Trajectories(every=1))
    np.testing.assert_allclose(kept.t, [0.0, 0.5, 1.0, 1.5, 2.0], rtol=0, atol=1e-12)
    assert full.t.shape == (sc.n_steps + 1,)
    assert kept.trajectories is not None
    assert full.trajectories is not None
    np.testing.assert_array_equal(kept.trajectories, full.trajectories[:, :: sc.keep_every])
    for name, values in full.metrics.items():
        np.testing.assert_array_equal(kept.metrics[name], values, err_msg=name)
    # a scenario without [output] every keeps every sample
    plain = simulate(sc.with_changes(output_every=0.0), controller="smc")
    assert plain.t.shape == full.t.shape


# ----------------------------------------------------------------------------- lean core


@pytest.mark.parametrize("runs", [1, LANES + 1])
def test_the_lean_core_gives_the_bits_of_the_full_core(
    runs: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A batch without wind or actuators runs in the lean core (the full one less their
    code); sent to the full core it gives the same bits (a lane group and a run alone)."""
    from stratoship.engine import batch

    plant = np.tile(PLANT.to_array(), (runs, 1)) * np.linspace(0.95, 1.05, runs)[:, None]
    kwargs: dict[str, Any] = {**YANG2019, "plant": plant, "duration": 4.0, "substeps": 2}
    lean_batch = batch.start_batch(controller=FLSFTSMC(), **kwargs)
    assert lean_batch.lean
    if runs > LANES:  # the leftover run fills a lane group, padded with copies of it
        assert [p.groups.tolist() for p in lean_batch._parts] == [
            [list(range(LANES)), [LANES] * LANES]
        ]
    lean = lean_batch.advance().result()
    monkeypatch.setattr(batch, "LEAN_CORE", False)
    full_batch = batch.start_batch(controller=FLSFTSMC(), **kwargs)
    assert not full_batch.lean
    full = full_batch.advance().result()
    assert lean.trajectories is not None
    assert full.trajectories is not None
    np.testing.assert_array_equal(lean.trajectories, full.trajectories)
    np.testing.assert_array_equal(lean.metrics, full.metrics)
    np.testing.assert_array_equal(lean.status, full.status)


def test_wind_actuators_or_other_aerodynamics_take_the_full_core() -> None:
    from stratoship.engine.batch import start_batch

    kwargs: dict[str, Any] = {**YANG2019, "plant": [PLANT], "duration": 0.02}
    assert start_batch(controller=SMC(), **kwargs).lean
    assert not start_batch(controller=SMC(), **{**kwargs, "wind": (1.0, 0.0)}).lean
    assert not start_batch(controller=SMC(), **{**kwargs, "aero": NoAero()}).lean
    sc = scenario_preset("station-calm")
    propellers = start_batch(
        plant=[sc.params], nominal=sc.params, controller=sc.law("pid"), aero=sc.aero,
        disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d, rho=sc.rho,
        duration=1.0, dt=sc.dt, actuators=sc.actuators,
    )  # fmt: skip
    assert not propellers.lean


def test_the_lean_core_text_fixes_its_switches_and_refuses_a_changed_kernel(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from stratoship.engine import codegen

    lean = codegen.core_text(16, lean=True)
    full = codegen.core_text(16, lean=False)
    for line, constant in codegen._LEAN_SWITCHES:
        name = line.split("=")[0].strip()
        assert f"    {name} = {constant}  # a lean core\n" in lean
        assert line in full
    assert "    L = 16  # this core's lane count\n" in lean
    assert "L = len(lanes)" not in lean.replace("``L = len(lanes)``", "")
    source = codegen._source

    def without_act(name: str) -> str:
        return source(name).replace("    act_on = act.on\n", "    act_on = bool(act.on)\n")

    monkeypatch.setattr(codegen, "_source", without_act)
    with pytest.raises(codegen.KernelError, match=r"kernel.py has 0 lines 'act_on = act.on'"):
        codegen.core_text(1, lean=True)


def test_a_first_lean_batch_compiles_its_law_elsewhere_and_one_lane_count(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A lean batch of 20 runs is one part (16 lanes): on a cold cache its core compiles in
    this process while another compiles the law's functions; a full batch of 20 (a group
    and four runs alone) compiles the second lane count in another process."""
    from stratoship.engine import batch

    asked: list[tuple[str | None, int, bool]] = []

    def elsewhere(law: object, core: str | None, L: int, *, lean: bool = False) -> None:
        asked.append((core, L, lean))

    for name in ("is_compiled", "law_is_compiled", "core_is_compiled"):
        monkeypatch.setattr(batch, name, lambda *a, **k: False)
    monkeypatch.setattr(batch, "compile_elsewhere", elsewhere)
    kwargs: dict[str, Any] = {**YANG2019, "plant": [PLANT] * 20, "duration": 0.02}
    batch.start_batch(controller=SMC(), **kwargs)._compile_in_parallel()
    assert asked == [(None, LANES, False)]
    asked.clear()
    batch.start_batch(controller=SMC(), **{**kwargs, "wind": (1.0, 0.0)})._compile_in_parallel()
    assert asked == [("run_groups_serial", 1, False)]


def test_precompile_of_a_law_alone_compiles_its_functions_and_no_core(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    from stratoship.control.registry import law_names

    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path),
        "STRATOSHIP_CACHE_DIR": str(tmp_path / "k"),
    }
    cmd = [sys.executable, "-m", "stratoship.engine.precompile", "none-law", "none", "1"]
    bad = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0
    assert bad.stderr.strip().splitlines() == [
        "precompile: no control law 'none-law'; laws are " + str(law_names())
    ]
    cmd[3] = "smc"
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    markers = sorted(p.name.split(".", 1)[1] for p in (tmp_path / "k").glob("*.compiled"))
    assert markers == ["law-1.compiled"]
