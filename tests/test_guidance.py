"""Guidance: the reference model, waypoints, file trajectories and the watch circle.

The filter's limits hold (speed, acceleration and yaw rate, to 1e-9 relative), it arrives,
it is Fossen's third-order filter where no limit binds, and its table is consistent (the
finite difference of each column against the next, within the bound its jerk allows);
waypoints are visited in order; a file's spline goes through the file's points; the watch
circle flies the constant target's bits; every law flies the yang2019 manoeuvre through the
reference model and arrives. docs/guidance.md reports the measured numbers.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from scipy.interpolate import CubicSpline
from scipy.linalg import expm

import stratoship as ss
from conftest import COL, PLANT, YANG2019
from stratoship.control.registry import BUILTIN_LAWS, law_class
from stratoship.engine import Trajectories, run_batch
from stratoship.guidance import (
    VANE_MIN_WIND,
    FileTrajectory,
    ReferenceModel,
    WatchCircle,
    Waypoints,
    reference_from_dict,
    vane_gain,
)
from stratoship.guidance_filter import cascade_gains
from stratoship.reference import simulate_reference
from stratoship.scenario import Scenario, ScenarioError
from stratoship.simulate import draw
from stratoship.wind import MeanWind, Tide, Turbulence, Wind

ETA0 = (150.0, 50.0, 0.001)
NU0 = (8.0, 3.0, 0.0)
TARGET = (1800.0, 950.0, 0.86)
#: Relative tolerance on the limits (they hold to rounding; measured <= 2e-14).
LIMIT_TOL = 1e-9


def _wrap(a: np.ndarray | float) -> Any:
    return np.angle(np.exp(1j * np.asarray(a)))


def _speeds(tab: np.ndarray) -> tuple[float, float, float]:
    """Peak horizontal speed, horizontal acceleration and yaw rate of a table."""
    return (
        float(np.hypot(tab[:, 3], tab[:, 4]).max()),
        float(np.hypot(tab[:, 6], tab[:, 7]).max()),
        float(np.abs(tab[:, 5]).max()),
    )


# ------------------------------------------------------------------ the reference model


CASES = {
    "paper": (ReferenceModel(), TARGET, ETA0, NU0),
    "fast": (ReferenceModel(omega_n=1.0, zeta=0.3), TARGET, ETA0, NU0),
    "slow-damped": (ReferenceModel(omega_n=0.2, zeta=2.0), TARGET, ETA0, NU0),
    "light-damping": (ReferenceModel(omega_n=0.2, zeta=0.5), TARGET, ETA0, NU0),
    "start-above-v_max": (
        ReferenceModel(omega_n=0.2, v_max=5.0, a_max=2.0),
        TARGET,
        ETA0,
        (0.0, -19.0, 0.0),
    ),
    "diagonal": (ReferenceModel(omega_n=0.2), (3000.0, 3000.0, 0.0), (0.0, 0.0, 0.0), (0, 0, 0)),
    "waypoints": (
        Waypoints(
            points=((1000.0, 0.0), (1000.0, 1000.0), (0.0, 1000.0)), omega_n=0.3, acceptance=20.0
        ),
        TARGET,
        ETA0,
        NU0,
    ),
    "waypoints-back": (
        Waypoints(points=((1000.0, 0.0), (0.0, 0.0)), acceptance=100.0, heading="fixed"),
        TARGET,
        ETA0,
        NU0,
    ),
}
T_LONG = np.arange(0.0, 600.0 + 1e-9, 0.05)


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_limits_hold_and_the_filter_arrives(case: str) -> None:
    ref, target, eta0, nu0 = CASES[case]
    tab = ref.table(T_LONG, target, eta0=eta0, nu0=nu0)
    v, a, r = _speeds(tab)
    assert v <= ref.v_max * (1.0 + LIMIT_TOL), (case, v / ref.v_max - 1.0)
    assert a <= ref.a_max * (1.0 + LIMIT_TOL), (case, a / ref.a_max - 1.0)
    assert r <= ref.r_max * (1.0 + LIMIT_TOL), (case, r / ref.r_max - 1.0)
    assert v >= 0.99 * ref.v_max  # a far set-point: the speed limit is what is flown
    # arrival: at the target, at rest, the heading the target's (the smallest angle)
    end = tab[-1]
    assert math.hypot(end[0] - target[0], end[1] - target[1]) < 1e-3, (case, end)
    assert abs(_wrap(end[2] - target[2])) < 1e-6
    assert np.abs(end[3:9]).max() < 1e-4


def test_the_diagonal_is_not_faster_than_an_axis() -> None:
    ref, target, eta0, nu0 = CASES["diagonal"]
    tab = ref.table(T_LONG, target, eta0=eta0, nu0=nu0)
    assert np.abs(tab[:, 3]).max() == pytest.approx(ref.v_max / math.sqrt(2.0), rel=1e-6)
    assert np.abs(tab[:, 4]).max() == pytest.approx(ref.v_max / math.sqrt(2.0), rel=1e-6)


def test_the_filter_is_fossens_third_order_filter_where_no_limit_binds() -> None:
    """A 10 m, 0.02 rad step with the limits far away: exactly Fossen (2021) eq. 12.13."""
    w, z = 0.3, 0.8
    ref = ReferenceModel(omega_n=w, zeta=z, v_max=1e3, a_max=1e3, r_max=1e3)
    t = np.arange(0.0, 60.0 + 1e-9, 0.01)
    tab = ref.table(t, (10.0, -4.0, 0.02), eta0=(0.0, 0.0, 0.0), nu0=(0.0, 0.0, 0.0))
    c = 2.0 * z + 1.0
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-(w**3), -c * w * w, -c * w]])
    for axis, step in ((0, 10.0), (1, -4.0), (2, 0.02)):
        # the error e = eta_d - r obeys e''' = A e from e(0) = -r
        exact = np.array([expm(A * tk) @ np.array([-step, 0.0, 0.0]) for tk in t[::50]])
        got = tab[::50][:, [axis, 3 + axis, 6 + axis]] - np.array([step, 0.0, 0.0])
        np.testing.assert_allclose(got, exact, rtol=0.0, atol=1e-9 * abs(step))
    assert cascade_gains(w, z) == pytest.approx((w / c, w, c * w))


@pytest.mark.parametrize("case", ["paper", "fast", "waypoints"])
def test_the_tables_derivatives_are_consistent(case: str) -> None:
    """Central differences at the engine's dt = 0.01 s against the next column.

    Bounds: the jerk is at most 2 k_a a_max (the lag toward a command within the disc), so
    |FD(eta_d) - eta_d_dot| <= h^2 / 6 * 2 k_a a_max and |FD(eta_d_dot) - eta_d_ddot| <=
    h / 2 * 2 k_a a_max (a Lipschitz acceleration); on the heading 2 k_v r_max replaces
    a_max.
    """
    ref, target, eta0, nu0 = CASES[case]
    h = 0.01
    t = np.arange(0.0, 200.0 + 1e-9, h)
    tab = ref.table(t, target, eta0=eta0, nu0=nu0)
    _, k_v, k_a = cascade_gains(ref.omega_n, ref.zeta)
    jerk = np.array([2 * k_a * ref.a_max] * 2 + [4 * k_a * k_v * ref.r_max])
    fd_pos = (tab[2:, 0:3] - tab[:-2, 0:3]) / (2 * h) - tab[1:-1, 3:6]
    fd_vel = (tab[2:, 3:6] - tab[:-2, 3:6]) / (2 * h) - tab[1:-1, 6:9]
    assert np.all(np.abs(fd_pos).max(axis=0) <= h * h / 6 * jerk + 1e-9), np.abs(fd_pos).max(0)
    assert np.all(np.abs(fd_vel).max(axis=0) <= h / 2 * jerk + 1e-9), np.abs(fd_vel).max(0)


def test_the_filter_starts_from_the_airship_and_turns_the_short_way() -> None:
    ref = ReferenceModel(omega_n=0.2, v_max=5.0)
    t = np.arange(0.0, 400.0, 0.1)
    tab = ref.table(t, (100.0, 0.0, -3.0), eta0=(0.0, 0.0, 3.0), nu0=(4.0, 1.0, 0.01))
    c, s = math.cos(3.0), math.sin(3.0)
    np.testing.assert_allclose(tab[0, 0:6], [0, 0, 3.0, 4 * c - s, 4 * s + c, 0.01], atol=1e-15)
    assert np.all(tab[0, 6:9] == 0.0)
    assert np.all(np.diff(tab[:, 2]) >= -1e-12)  # up through pi, not down through 0
    assert tab[-1, 2] == pytest.approx(2 * math.pi - 3.0, abs=1e-6)
    fast = ref.table([0.0], (100.0, 0.0, 0.0), eta0=(0.0, 0.0, 0.0), nu0=(30.0, 40.0, 0.0))
    np.testing.assert_allclose(fast[0, 3:5], [3.0, 4.0])  # 50 m/s scaled back to v_max


def test_a_reference_model_needs_the_initial_pose() -> None:
    with pytest.raises(ValueError, match="initial pose"):
        ReferenceModel().table([0.0], TARGET)


# ------------------------------------------------------------------------- waypoints


def test_waypoints_are_visited_in_order_with_the_heading_along_the_leg() -> None:
    ref, target, eta0, nu0 = CASES["waypoints"]
    tab = ref.table(T_LONG, target, eta0=eta0, nu0=nu0)
    first = []
    for p in (*ref.points, target[0:2]):
        d = np.hypot(tab[:, 0] - p[0], tab[:, 1] - p[1])
        assert d.min() < ref.acceptance, (p, d.min())
        first.append(int(np.argmax(d < ref.acceptance)))
    assert first == sorted(first), first
    # on the second leg (1000, 0) -> (1000, 1000), as it reaches its end, the nose points +y
    assert abs(_wrap(tab[first[1] - 1, 2] - math.pi / 2)) < 0.01
    fixed = Waypoints(points=ref.points, acceptance=20.0, omega_n=0.3, heading="fixed")
    assert np.allclose(
        fixed.table(T_LONG, target, eta0=eta0, nu0=nu0)[2000:, 2], target[2], atol=1e-3
    )


# ------------------------------------------------------------------ file trajectories


def _write_trajectory(path: Path, *, psi: bool = True, end: float = 400.0) -> np.ndarray:
    t = np.arange(0.0, end + 1e-9, 20.0)
    x = 100.0 + 5.0 * t + 80.0 * np.sin(t / 60.0)
    y = 50.0 + 60.0 * np.cos(t / 45.0)
    h = np.arctan2(np.gradient(y, t), np.gradient(x, t))
    cols = [t, x, y, h] if psi else [t, x, y]
    header = "t,x,y,psi" if psi else "t,x,y"
    rows = "\n".join(",".join(repr(float(v)) for v in r) for r in np.stack(cols, axis=1))
    path.write_text(f"# a test trajectory\n{header}\n{rows}\n", encoding="utf-8")
    return np.stack(cols, axis=1)


def _scenario_text(reference: str, duration: float = 400.0) -> str:
    base = ss.scenario_preset("yang2019").with_changes(duration=duration).to_toml()
    return base + "\n[reference]\n" + reference + "\n"


def test_the_file_spline_goes_through_the_files_points(tmp_path: Path) -> None:
    samples = _write_trajectory(tmp_path / "traj.csv")
    (tmp_path / "sc.toml").write_text(_scenario_text('kind = "trajectory"\nfile = "traj.csv"'))
    sc = Scenario.from_file(tmp_path / "sc.toml")  # the file is relative to the scenario
    ref = sc.reference
    assert isinstance(ref, FileTrajectory)
    tab = ref.table(samples[:, 0], sc.eta_d)
    np.testing.assert_allclose(tab[:, 0:3], samples[:, 1:4], rtol=0.0, atol=1e-9)
    t = np.arange(0.0, 400.0 + 1e-9, 0.01)
    tab = ref.table(t, sc.eta_d)
    for j, col in enumerate((samples[:, 1], samples[:, 2], np.unwrap(samples[:, 3]))):
        spline = CubicSpline(samples[:, 0], col)
        for d in range(3):
            np.testing.assert_allclose(tab[:, 3 * d + j], spline(t, d), rtol=0, atol=1e-12)
    # the derivatives are the spline's: the table is consistent to O(h^2)
    h = 0.01
    fd = (tab[2:, 0:6] - tab[:-2, 0:6]) / (2 * h) - tab[1:-1, 3:9]
    assert np.abs(fd).max() < 1e-5
    # tangent heading from a file without psi: psi_d_dot is the derivative of psi_d
    _write_trajectory(tmp_path / "xy.csv", psi=False)
    tangent = FileTrajectory.from_file(tmp_path / "xy.csv", heading="tangent")
    tt = tangent.table(t, sc.eta_d)
    fd = (tt[2:, 2] - tt[:-2, 2]) / (2 * h) - tt[1:-1, 5]
    assert np.abs(fd).max() < 1e-6
    # psi_d_ddot holds the spline's third derivative, piecewise constant: next to a knot the
    # central difference straddles its jump (measured 3.6e-5 rad/s^2), elsewhere it is exact
    fd = (tt[2:, 5] - tt[:-2, 5]) / (2 * h) - tt[1:-1, 8]
    near = np.abs(t[1:-1, None] - samples[None, :, 0]).min(axis=1) < 1.5 * h
    assert np.abs(fd[~near]).max() < 1e-9
    assert np.abs(fd[near]).max() < 1e-4


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,x\n0,1\n400,2\n", "must name the columns t, x, y"),
        ("t,x,y,z\n0,1,1,1\n400,2,2,2\n", "must name the columns t, x, y"),
        ("t,x,y\n0,1,1\n400,two,2\n", "column x row 2 is not a number"),
        ("t,x,y\n0,1,1\n300,2,2\n", "covers t = 0..300 s, the simulation needs 0..400 s"),
        ("t,x,y\n5,1,1\n400,2,2\n", "covers t = 5..400 s"),
        ("t,x,y\n0,1,1\n0,2,2\n", "strictly increasing"),
        ("t,x,y\n0,1,1\n", "at least 2 samples"),
        ("", "empty"),
    ],
)
def test_a_bad_trajectory_file_is_refused(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "traj.csv").write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=match):
        Scenario.from_toml(_scenario_text('kind = "trajectory"\nfile = "traj.csv"'), base=tmp_path)


def test_a_missing_trajectory_file_and_a_doubled_heading_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"reference.file .*no such file"):
        Scenario.from_toml(_scenario_text('kind = "trajectory"\nfile = "nope.csv"'), base=tmp_path)
    _write_trajectory(tmp_path / "traj.csv")
    with pytest.raises(ScenarioError, match="psi column"):
        Scenario.from_toml(
            _scenario_text('kind = "trajectory"\nfile = "traj.csv"\nheading = "tangent"'),
            base=tmp_path,
        )


# ----------------------------------------------------------------------- watch circle


def test_the_watch_circle_flies_the_constant_targets_bits() -> None:
    sc = ss.scenario_preset("yang2019").with_changes(duration=20.0)
    held = sc.with_changes(reference=WatchCircle(radius=50.0))
    assert held.watch_radius == 50.0
    assert sc.watch_radius is None
    a = ss.simulate(sc, controller="smc", nominal=True)[0]
    b = ss.simulate(held, controller="smc", nominal=True)[0]
    assert np.array_equal(a.data, b.data, equal_nan=True)
    back = Scenario.from_toml(held.to_toml())
    assert back == held
    assert back.watch_radius == 50.0


# ------------------------------------------------------ a weathervaning watch circle

#: A wind that turns round once in 200 s (a 6 m/s rotating tide on 2 m/s along x), with
#: turbulence: the paper's airship on a weathervaning watch circle for 120 s.
TURNING = Wind(
    (MeanWind((2.0, 0.0), where="wind"), Tide((6.0, 0.0), 200.0, 0.0, where="wind.tides[0]"),
     Tide((0.0, 6.0), 200.0, -math.pi / 2, where="wind.tides[1]")),
    Turbulence(sigma=0.5),
)  # fmt: skip
VANE = WatchCircle(radius=100.0, heading="wind", heading_time_constant=20.0)


def _vane_scenario(duration: float = 120.0) -> Scenario:
    return ss.scenario_preset("yang2019").with_changes(
        wind=TURNING, reference=VANE, duration=duration, eta0=(0.0, 0.0, 0.0),
        eta_d=(0.0, 0.0, 0.0), nu0=(0.0, 0.0, 0.0),
    )  # fmt: skip


def _filtered_headings(run: ss.SimulationResult, gain: float, psi0: float) -> np.ndarray:
    """The heading asked for at each sample, recomputed from the logged wind: the filter of
    :class:`WatchCircle`'s docstring, in plain NumPy."""
    w = run.data[:, [COL["wind_x"], COL["wind_y"]]]
    out = np.empty(w.shape[0])
    out[0] = psi0
    f = w[0].copy()
    for k in range(1, w.shape[0]):
        out[k] = math.atan2(-f[1], -f[0]) if math.hypot(*f) >= VANE_MIN_WIND else out[k - 1]
        f = f + gain * (w[k] - f)
    return out


def test_the_vane_heads_into_the_filtered_wind_it_measured() -> None:
    sc = _vane_scenario()
    run = ss.simulate(sc, controller="smc", seed=3)[0]
    assert run.ok
    asked = run.data[:, COL["psi"]] - run.data[:, COL["e_psi"]]
    expected = _filtered_headings(run, vane_gain(VANE, sc.dt), 0.0)
    np.testing.assert_allclose(np.angle(np.exp(1j * (asked - expected))), 0.0, atol=1e-12)
    # the wind turned round, and the heading asked for with it
    turned = np.unwrap(expected)
    assert turned.max() - turned.min() > math.pi
    assert vane_gain(VANE, sc.dt) == pytest.approx(1.0 - math.exp(-sc.dt / 20.0), rel=1e-15)
    assert vane_gain(WatchCircle(radius=100.0), sc.dt) == 0.0


def test_the_engine_weathervanes_as_the_numpy_reference_does() -> None:
    sc = _vane_scenario(30.0)
    law = sc.law("smc")
    d = draw(sc, seed=3, stop=1)
    kw: dict[str, Any] = dict(
        nominal=sc.params, controller=law, aero=sc.aero, disturbance=sc.disturbance,
        eta0=d.eta0[0], nu0=d.nu0[0], eta_d=d.eta_d[0], rho=sc.rho, duration=sc.duration,
        dt=sc.dt, substeps=sc.substeps, wind=sc.wind, limits=sc.limits, reference=sc.reference,
    )  # fmt: skip
    plant = ss.AirshipParams.from_array(d.params[0])
    engine = run_batch(plant=[plant], save=Trajectories(), seed=3, runs=[0], **kw)
    ref = simulate_reference(plant=plant, seed=3, run=0, **kw).trajectory
    for name in ("x", "y", "psi", "u", "v", "r", "e_psi", "tau_u", "tau_v", "tau_r"):
        a, b = engine.trajectories[0][:, COL[name]], ref[:, COL[name]]
        scale = max(1.0, float(np.abs(b).max()))
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-8 * scale, err_msg=name)


def test_the_stepper_weathervanes_as_the_engine_given_the_wind() -> None:
    sc = _vane_scenario()
    run = ss.simulate(sc, controller="smc", seed=3)[0]
    stepper = ss.Stepper(sc, controller="smc")
    state = [COL[c] for c in ("x", "y", "psi", "u", "v", "r")]
    wind = [COL["wind_x"], COL["wind_y"]]
    taus = np.array(
        [
            stepper.command(t, row[state[:3]], row[state[3:]], wind=row[wind])
            for t, row in zip(run.t, run.data, strict=True)
        ]
    )
    logged = run.data[:, [COL["tau_u"], COL["tau_v"], COL["tau_r"]]]
    scale = np.maximum(np.linalg.norm(logged, axis=1), 1.0)  # tau = 0 at t = 0: on target
    assert np.max(np.linalg.norm(taus - logged, axis=1) / scale) <= 1e-12
    stepper.reset()
    with pytest.raises(ValueError, match=r"^wind \(the measured \(w_x, w_y\), m/s\) is required"):
        stepper.command(0.0, run.data[0, state[:3]], run.data[0, state[3:]])
    with pytest.raises(ValueError, match="wind must be finite"):
        stepper.command(0.0, run.data[0, state[:3]], run.data[0, state[3:]], wind=[1.0, math.nan])
    with pytest.raises(ValueError, match="wind must be 2 numbers"):
        stepper.command(0.0, run.data[0, state[:3]], run.data[0, state[3:]], wind=[1.0])


def test_a_weathervaning_start_points_every_run_into_its_wind() -> None:
    base = ss.scenario_preset("yang2019").with_changes(
        reference=WatchCircle(radius=100.0, heading="wind", start_into_wind=True)
    )
    sc = base.with_changes(wind=Wind((MeanWind((3.0, -4.0), where="wind"),)))
    d = draw(sc, seed=5, stop=3)
    np.testing.assert_allclose(d.eta0[:, 2], math.atan2(4.0, -3.0), rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(d.eta_d[:, 2], math.atan2(4.0, -3.0), rtol=0.0, atol=1e-15)
    plain = draw(sc.with_changes(reference=VANE), seed=5, stop=3)
    np.testing.assert_array_equal(d.eta0[:, :2], plain.eta0[:, :2])
    np.testing.assert_array_equal(d.params, plain.params)
    # below VANE_MIN_WIND the scenario's headings are kept
    calm = base.with_changes(wind=Wind((MeanWind((0.3, 0.0), where="wind"),)))
    d_calm = draw(calm, seed=5, stop=3)
    np.testing.assert_array_equal(d_calm.eta0, draw(calm.with_changes(reference=VANE), seed=5,
                                                    stop=3).eta0)  # fmt: skip


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"heading": "upwind"}, ("reference.heading", "'upwind'")),
        ({"heading_time_constant": -60.0}, ("reference.heading_time_constant", "-60")),
        ({"start_into_wind": "yes"}, ("reference.start_into_wind", "'yes'")),
    ],
)
def test_a_bad_vane_in_a_scenario_file_exits_2_with_one_line(
    change: dict[str, Any], words: tuple[str, ...], tmp_path: Path
) -> None:
    data = tomllib.loads(_vane_scenario(1.0).to_toml())
    data["reference"].update(change)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    proc = subprocess.run(
        [sys.executable, "-m", "stratoship", "simulate", "--scenario", str(path), "--out",
         str(tmp_path / "out")], cwd=tmp_path, capture_output=True, text=True, timeout=600,
        check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("stratoship: error: "), proc.stderr
    for word in words:
        assert word in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_fixed_heading_watch_circle_writes_no_vane_keys() -> None:
    assert WatchCircle(radius=5.0).to_dict() == {"kind": "watch-circle", "radius": 5.0}
    vane = WatchCircle(radius=5.0, heading="wind", heading_time_constant=60.0,
                       start_into_wind=True)  # fmt: skip
    assert reference_from_dict(vane.to_dict()) == vane
    unread = WatchCircle(radius=5.0, heading_time_constant=60.0)  # given, so written back
    assert reference_from_dict(unread.to_dict()) == unread


# ------------------------------------------------------------ TOML and bad input rules


@pytest.mark.parametrize(
    "reference",
    [
        ReferenceModel(omega_n=0.2, zeta=0.9, v_max=15.0, a_max=0.4, r_max=0.03),
        Waypoints(points=((1000.0, 0.0), (1000.0, 800.0)), acceptance=30.0, heading="fixed"),
        WatchCircle(radius=120.0),
        FileTrajectory(t=(0.0, 100.0, 300.0), x=(0.0, 10.0, 5.0), y=(1.0, 2.0, 3.0)),
    ],
    ids=lambda r: r.kind,
)
def test_every_new_kind_round_trips_through_toml(reference: ss.Reference) -> None:
    sc = ss.scenario_preset("yang2019").with_changes(reference=reference)
    text = sc.to_toml()
    back = Scenario.from_toml(text)
    assert back.reference == reference
    assert back.to_toml() == text


def test_a_trajectory_file_round_trips_by_its_path(tmp_path: Path) -> None:
    _write_trajectory(tmp_path / "traj.csv")
    sc = ss.scenario_preset("yang2019").with_changes(
        duration=400.0, reference=FileTrajectory.from_file(tmp_path / "traj.csv")
    )
    back = Scenario.from_toml(sc.to_toml())
    assert back.reference == sc.reference
    assert back.to_toml() == sc.to_toml()


@pytest.mark.parametrize(
    ("section", "match"),
    [
        ({"kind": "reference-model", "v_max": -20.0}, r"reference.v_max must be > 0, got -20"),
        ({"kind": "reference-model", "zeta": 0.0}, r"reference.zeta must be > 0, got 0"),
        ({"kind": "reference-model", "omega_n": "fast"}, "reference.omega_n must be a number"),
        ({"kind": "reference-model", "a_max": math.inf}, "reference.a_max must be finite"),
        ({"kind": "reference-model", "r_max": -1.0}, "reference.r_max must be > 0"),
        ({"kind": "reference-model", "vmax": 20.0}, "unknown key 'reference.vmax'"),
        ({"kind": "waypoints", "points": []}, "reference.points must be a non-empty list"),
        ({"kind": "waypoints"}, "reference.points is required"),
        ({"kind": "waypoints", "points": [[1.0, 2.0, 3.0]]}, r"reference.points\[0\] must be"),
        ({"kind": "waypoints", "points": [[1.0, "a"]]}, r"reference.points\[0\]\[1\] must be"),
        ({"kind": "waypoints", "points": [[1, 2]], "acceptance": 0.0}, "reference.acceptance"),
        ({"kind": "waypoints", "points": [[1, 2]], "heading": "up"}, "reference.heading must"),
        ({"kind": "watch-circle"}, "reference.radius .* is required"),
        ({"kind": "watch-circle", "radius": -5.0}, "reference.radius must be > 0, got -5"),
        ({"kind": "watch-circle", "radius": 5.0, "R": 5.0}, "unknown key 'reference.R'"),
        (
            {"kind": "watch-circle", "radius": 5.0, "heading": "upwind"},
            "reference.heading must be 'fixed' or 'wind', got 'upwind'",
        ),
        (
            {"kind": "watch-circle", "radius": 5.0, "heading": "wind", "heading_time_constant": 0},
            "reference.heading_time_constant must be > 0, got 0",
        ),
        (
            {"kind": "watch-circle", "radius": 5.0, "heading_time_constant": math.nan},
            "reference.heading_time_constant must be finite",
        ),
        (
            {"kind": "watch-circle", "radius": 5.0, "heading_time_constant": "slow"},
            "reference.heading_time_constant must be a number",
        ),
        (
            {"kind": "watch-circle", "radius": 5.0, "heading": "wind", "start_into_wind": 1},
            "reference.start_into_wind must be true or false, got 1",
        ),
        (
            {"kind": "watch-circle", "radius": 5.0, "start_into_wind": True},
            "reference.start_into_wind = true needs reference.heading = 'wind'",
        ),
        ({"kind": "trajectory"}, "reference.file is required"),
        ({"kind": "trajectory", "file": 3}, "reference.file must be a file path"),
        ({"kind": "trajectory", "file": "a.csv", "x": [1]}, "unknown key 'reference.x'"),
        ({"kind": "holding"}, "reference.kind must be one of"),
    ],
)
def test_bad_reference_sections_are_refused(section: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        reference_from_dict(section)


# -------------------------------------------------------------------- closed loop


GUIDED = ReferenceModel(omega_n=0.2, zeta=1.0, v_max=20.0, a_max=0.5, r_max=0.05)
LAWS = [name for name in BUILTIN_LAWS if name != "none"]
#: Bound on the airship's peak speed over v_max (measured worst: see docs/guidance.md).
SPEED_OVERSHOOT = 0.02


@pytest.mark.parametrize("law", LAWS)
def test_every_law_flies_the_manoeuvre_through_the_reference_model(law: str) -> None:
    sc = ss.scenario_preset("yang2019").with_changes(reference=GUIDED, duration=250.0)
    run = ss.simulate(sc, controller=law, nominal=True)[0]
    assert run.ok, run.status
    end = run.data[-1]
    final = math.hypot(end[COL["x"]] - TARGET[0], end[COL["y"]] - TARGET[1])
    assert final < 1.0, (law, final)
    peak = float(np.hypot(run.data[:, COL["u"]], run.data[:, COL["v"]]).max())
    assert peak <= GUIDED.v_max * (1.0 + SPEED_OVERSHOOT), (law, peak)


def test_the_engine_flies_the_reference_model_as_the_numpy_reference_does() -> None:
    law = law_class("smc")()
    kw = dict(YANG2019, duration=10.0, reference=GUIDED)
    engine = run_batch(plant=[PLANT], controller=law, save=Trajectories(), **kw).trajectories[0]
    ref = simulate_reference(plant=PLANT, controller=law, **kw).trajectory
    for name in ("x", "y", "psi", "u", "v", "r", "e_x", "e_y", "tau_u", "tau_v", "tau_r"):
        a, b = engine[:, COL[name]], ref[:, COL[name]]
        scale = max(1.0, float(np.abs(b).max()))
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-8 * scale, err_msg=name)


def test_the_stepper_follows_the_reference_model_as_the_engine() -> None:
    sc = ss.scenario_preset("yang2019").with_changes(reference=GUIDED, duration=30.0)
    run = ss.simulate(sc, controller="smc", seed=4)[0]
    stepper = ss.Stepper(sc, controller="smc")
    state = [COL[c] for c in ("x", "y", "psi", "u", "v", "r")]
    taus = np.array(
        [
            stepper.command(t, row[state[:3]], row[state[3:]])
            for t, row in zip(run.t, run.data, strict=True)
        ]
    )
    logged = run.data[:, [COL["tau_u"], COL["tau_v"], COL["tau_r"]]]
    rel = np.linalg.norm(taus - logged, axis=1) / np.linalg.norm(logged, axis=1)
    assert rel.max() <= 1e-12
