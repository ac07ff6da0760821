"""Tests of the U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562) implementation.

Reference values are quoted from the standard. The seven lower layers are defined in
*geopotential* altitude H, while :func:`us1976` takes *geometric* altitude z; values that
the standard tabulates at a layer base H (e.g. 0.36391 kg/m^3 at H = 11 km') are therefore
checked at the geometric altitude z = r0 H / (r0 - H) (11 019.1 m), and values from the
geometric-altitude Table I are checked at z itself.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stratoship.atmosphere import AtmosphereState, density, us1976, us1976_density

R0 = 6356766.0  # m, effective Earth radius of the standard
Z_MAX = 86000.0

# Five-significant-figure table entries: half a unit in the last place is at most 5e-5
# relative, so 1e-4 is a real check (ten times tighter than 1e-3).
REL_TABLE = 1e-4
# Layer-base pressures are published to seven significant figures.
REL_BASE = 1e-6


def geometric(h: float) -> float:
    """Geometric altitude (m) of geopotential altitude ``h`` (m')."""
    return R0 * h / (R0 - h)


def geopotential(z: float) -> float:
    """Geopotential altitude (m') of geometric altitude ``z`` (m)."""
    return R0 * z / (R0 + z)


# --- Published values ---------------------------------------------------------------------


def test_sea_level() -> None:
    state = us1976(0.0)
    assert isinstance(state, AtmosphereState)
    assert state.altitude == 0.0
    assert state.temperature == pytest.approx(288.15, rel=1e-12)
    assert state.pressure == pytest.approx(101325.0, rel=1e-12)
    assert state.density == pytest.approx(1.2250, rel=REL_TABLE)
    assert state.speed_of_sound == pytest.approx(340.29, rel=REL_TABLE)
    assert density(0.0) == pytest.approx(1.2250, rel=REL_TABLE)


@pytest.mark.parametrize(
    ("h_geopotential", "rho"),
    [
        (11000.0, 0.36391),
        (20000.0, 0.088035),
        (32000.0, 0.013225),
        (47000.0, 1.4275e-3),
        (51000.0, 8.6160e-4),
        (71000.0, 6.4211e-5),
    ],
)
def test_density_at_layer_bases(h_geopotential: float, rho: float) -> None:
    """Layer-base densities of the standard, tabulated at geopotential altitude."""
    assert density(geometric(h_geopotential)) == pytest.approx(rho, rel=REL_TABLE)


@pytest.mark.parametrize(
    ("h_geopotential", "pressure"),
    [
        (11000.0, 2.263206e4),
        (20000.0, 5.474889e3),
        (32000.0, 8.680187e2),
        (47000.0, 1.109063e2),
        (51000.0, 6.693887e1),
        (71000.0, 3.956420e0),
        (84852.0, 3.733836e-1),
    ],
)
def test_pressure_at_layer_bases(h_geopotential: float, pressure: float) -> None:
    """The seven-digit layer-base pressures P_b of the standard (its Table 4)."""
    z = min(geometric(h_geopotential), Z_MAX)
    assert us1976(z).pressure == pytest.approx(pressure, rel=REL_BASE)


def test_brief_values_at_geopotential_bases() -> None:
    """T(20 km') = 216.65 K, T(32 km') = 228.65 K and P(20 km') = 5474.9 Pa."""
    assert us1976(geometric(20000.0)).temperature == pytest.approx(216.65, rel=1e-9)
    assert us1976(geometric(32000.0)).temperature == pytest.approx(228.65, rel=1e-9)
    assert us1976(geometric(20000.0)).pressure == pytest.approx(5474.9, rel=REL_TABLE)


@pytest.mark.parametrize(
    ("z", "temperature", "pressure", "rho"),
    [
        (11000.0, 216.774, 2.2700e4, 0.36480),
        (20000.0, 216.650, 5.5293e3, 0.088910),
        (32000.0, 228.490, 8.8906e2, 0.013555),
        (86000.0, 186.946, 3.7338e-1, 6.958e-6),
    ],
)
def test_geometric_table(z: float, temperature: float, pressure: float, rho: float) -> None:
    """Entries of the geometric-altitude Table I (temperature at 86 km is T_M)."""
    state = us1976(z)
    assert state.altitude == z
    assert state.temperature == pytest.approx(temperature, rel=1e-5)
    assert state.pressure == pytest.approx(pressure, rel=REL_TABLE)
    assert state.density == pytest.approx(rho, rel=REL_TABLE)


def test_temperature_at_20_km_geometric() -> None:
    # 20 km geometric is H = 19 937 m', inside the isothermal 11-20 km' layer.
    assert us1976(20000.0).temperature == pytest.approx(216.65, rel=1e-12)


def test_ideal_gas_and_speed_of_sound_consistency() -> None:
    r_air = 8.31432 / 28.9644e-3
    for z in np.linspace(0.0, Z_MAX, 173):
        s = us1976(float(z))
        assert s.density == pytest.approx(s.pressure / (r_air * s.temperature), rel=1e-14)
        assert s.speed_of_sound == pytest.approx(math.sqrt(1.4 * r_air * s.temperature), rel=1e-14)


# --- Continuity at the layer boundaries ---------------------------------------------------

BOUNDARIES = [11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0]


@pytest.mark.parametrize("h_boundary", BOUNDARIES)
def test_continuity_across_boundaries(h_boundary: float) -> None:
    z_b = geometric(h_boundary)
    below, above = z_b - 1e-7, z_b + 1e-7
    # make sure the two points really fall in different layers
    assert geopotential(below) < h_boundary < geopotential(above)
    lo, hi = us1976(below), us1976(above)
    assert hi.pressure == pytest.approx(lo.pressure, rel=1e-9)
    assert hi.density == pytest.approx(lo.density, rel=1e-9)
    assert hi.temperature == pytest.approx(lo.temperature, rel=1e-9)


@pytest.mark.parametrize("h_boundary", BOUNDARIES)
def test_continuity_adjacent_floats(h_boundary: float) -> None:
    """Same check with the closest representable altitudes on each side."""
    z_b = geometric(h_boundary)
    while geopotential(z_b) >= h_boundary:
        z_b = math.nextafter(z_b, -math.inf)
    below = z_b
    above = math.nextafter(below, math.inf)
    while geopotential(above) < h_boundary:
        above = math.nextafter(above, math.inf)
    assert us1976(above).pressure == pytest.approx(us1976(below).pressure, rel=1e-12)


# --- Monotonicity -------------------------------------------------------------------------


def test_density_strictly_decreasing_dense_grid() -> None:
    z = np.linspace(0.0, Z_MAX, 860_001)  # 0.1 m spacing
    rho = us1976_density(z)
    assert np.all(np.diff(rho) < 0.0)
    assert np.all(rho > 0.0)


def test_pressure_strictly_decreasing_scalar_grid() -> None:
    values = [us1976(float(z)).pressure for z in range(0, 86001, 10)]
    assert all(b < a for a, b in itertools.pairwise(values))


@given(
    st.floats(min_value=0.0, max_value=Z_MAX - 1e-3),
    st.floats(min_value=1e-3, max_value=Z_MAX),
)
def test_density_strictly_decreasing_hypothesis(z: float, dz: float) -> None:
    z2 = min(z + dz, Z_MAX)
    if z2 - z < 1e-3:  # clipped at the top: keep a resolvable separation
        z = z2 - 1e-3
    assert density(z2) < density(z)


# --- Vectorised form ----------------------------------------------------------------------


def test_vectorised_matches_scalar_grid() -> None:
    z = np.concatenate(
        [
            np.linspace(0.0, Z_MAX, 4001),
            [geometric(h) + d for h in BOUNDARIES for d in (-1e-7, 0.0, 1e-7)],
        ]
    )
    vec = us1976_density(z)
    scalar = np.array([density(float(v)) for v in z])
    assert vec.shape == z.shape
    assert vec.dtype == np.float64
    np.testing.assert_allclose(vec, scalar, rtol=1e-13, atol=0.0)


@given(st.lists(st.floats(min_value=0.0, max_value=Z_MAX), min_size=1, max_size=50))
def test_vectorised_matches_scalar_hypothesis(zs: list[float]) -> None:
    np.testing.assert_allclose(us1976_density(zs), [density(v) for v in zs], rtol=1e-13, atol=0.0)


def test_vectorised_shapes() -> None:
    out0 = us1976_density(1000.0)
    assert isinstance(out0, np.ndarray)
    assert out0.shape == ()
    assert float(out0) == pytest.approx(density(1000.0), rel=1e-13)
    grid = np.array([[0.0, 1000.0], [20000.0, 86000.0]])
    out2 = us1976_density(grid)
    assert out2.shape == (2, 2)
    assert out2[1, 1] == pytest.approx(density(86000.0), rel=1e-13)
    assert us1976_density([]).shape == (0,)


# --- Input validation ---------------------------------------------------------------------

BAD = [(-1.0, "-1"), (86001.0, "86001"), (math.nan, "nan"), (math.inf, "inf"), (-math.inf, "inf")]


@pytest.mark.parametrize(("value", "text"), BAD)
@pytest.mark.parametrize("func", [us1976, density, us1976_density])
def test_bad_altitude_raises(func: object, value: float, text: str) -> None:
    assert callable(func)
    with pytest.raises(ValueError, match=r"altitude must be in \[0, 86000\] m, got ") as info:
        func(value)
    assert text in str(info.value)


@pytest.mark.parametrize(("value", "text"), BAD)
def test_bad_value_inside_array_is_named(value: float, text: str) -> None:
    with pytest.raises(ValueError, match=r"altitude must be in \[0, 86000\] m") as info:
        us1976_density([0.0, 5000.0, value, 10000.0])
    assert text in str(info.value)


def test_int_inputs_and_range_ends_accepted() -> None:
    assert us1976(0).altitude == 0.0
    assert us1976(86000).altitude == 86000.0
    assert density(-0.0) == density(0.0)
    assert us1976_density([0, 86000]).shape == (2,)
