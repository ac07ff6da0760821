"""The yaw divergence of a hull held nose into a steady wind (stratoship.study.stability)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stratoship import scenario_preset
from stratoship.disturbances import Disturbance
from stratoship.model.aero import AeroModel, NoAero
from stratoship.params import AirshipParams
from stratoship.reference import n_term, plant_rhs
from stratoship.study.stability import yaw_divergence

Airship = tuple[AirshipParams, AeroModel, float]


@pytest.fixture(scope="module")
def haps20() -> Airship:
    """haps20 and its air at 20 km (the station presets')."""
    sc = scenario_preset("station-windy")
    return sc.params, sc.aero, sc.rho


def test_a_hull_without_munk_moment_or_aerodynamics_is_neutral(haps20: Airship) -> None:
    params, _, rho = haps20
    # equal added masses: no Munk moment; no aerodynamics: no restoring moment either
    result = yaw_divergence(params.replace(m_u=params.m_v), NoAero(), rho, 15.0)
    assert abs(result.rate) < 1e-6
    assert np.all(np.abs(result.eigenvalues) < 1e-6)


def test_haps20_diverges_and_the_fins_slow_it(haps20: Airship) -> None:
    params, aero, rho = haps20
    with_fins = yaw_divergence(params, aero, rho, 15.0)
    munk_only = yaw_divergence(params, NoAero(), rho, 15.0)
    assert with_fins.rate > 0.0
    assert 0.0 < with_fins.rate < munk_only.rate  # C_n's restoring moment undoes part
    assert with_fins.e_folding == pytest.approx(1.0 / with_fins.rate)
    assert with_fins.doubling == pytest.approx(math.log(2.0) / with_fins.rate)


def test_the_rate_scales_with_the_airspeed(haps20: Airship) -> None:
    params, aero, rho = haps20
    # quadratic aerodynamics and the Munk moment: every force ~ V^2, so eigenvalues ~ V
    r5 = yaw_divergence(params, aero, rho, 5.0).rate
    r20 = yaw_divergence(params, aero, rho, 20.0).rate
    assert r20 == pytest.approx(4.0 * r5, rel=1e-6)


def test_the_unstable_mode_grows_at_the_rate_in_the_nonlinear_model(haps20: Airship) -> None:
    params, aero, rho = haps20
    V = 12.0
    result = yaw_divergence(params, aero, rho, V)
    values, vectors = np.linalg.eig(result.jacobian)
    mode = np.real(vectors[:, int(np.argmax(values.real))])
    eps = 1e-6 / np.max(np.abs(mode))
    x0 = np.zeros(6)
    x0[[2, 3, 4, 5]] = eps * mode  # psi, u, v, r along the unstable mode
    tau = n_term(params, aero, rho, np.zeros(3), np.array([V, 0.0, 0.0]))

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return plant_rhs(t, x, tau, params, aero, rho, Disturbance(), (-V, 0.0))

    T = 3.0 / result.rate
    sol = solve_ivp(f, (0.0, T), x0, method="DOP853", rtol=1e-11, atol=1e-16)
    assert sol.success
    big = np.abs(mode) > 0.1 * np.max(np.abs(mode))  # the mode's components, not its zeros
    assert np.count_nonzero(big) >= 2
    start = x0[[2, 3, 4, 5]][big]
    end = sol.y[[2, 3, 4, 5], -1][big]
    np.testing.assert_allclose(end / start, math.exp(result.rate * T), rtol=2e-3)


@pytest.mark.parametrize("value", [0.0, -3.0, math.nan, math.inf, True, "15"])
def test_a_bad_airspeed_is_refused_by_name(haps20: Airship, value: object) -> None:
    params, aero, rho = haps20
    with pytest.raises(ValueError, match=r"^airspeed must be"):
        yaw_divergence(params, aero, rho, value)  # type: ignore[arg-type]


def test_a_bad_density_is_refused_by_name(haps20: Airship) -> None:
    params, aero, _ = haps20
    with pytest.raises(ValueError, match=r"^rho must be > 0, got -1"):
        yaw_divergence(params, aero, -1.0, 10.0)
