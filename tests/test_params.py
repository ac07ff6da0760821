"""Tests of the airship parameters: Table 1 presets, validation, uncertainty sampling.

Reference: Yang (2019), Table 1 (as printed) and Section 4 ("all the parameters are
uncertain with a random error of the order of 15%"); /work/shared/spec/paper-model.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stratoship.params import PARAM_NAMES, PRESETS, AirshipParams, preset
from stratoship.scenario import scenario_preset
from stratoship.simulate import draw_plants

# Table 1 of Yang (2019), as printed (kg, kg, kg, kg m^2, kg m^2, m, m, m, m^3).
TABLE1 = {
    "m": 9.07e3,
    "m_u": 1.12e3,
    "m_v": 7.24e3,
    "I_z": 18.76e8,
    "I_r": 9.1,
    "x_G": 0.0,
    "y_G": 0.0,
    "z_G": 10.0,
    "K": 1.03e5,
}
# The documented physically plausible yaw inertia (docs/model.md, spec "Decision (inertia)").
PLAUSIBLE = {**TABLE1, "I_z": 1.876e7, "I_r": 9.1e6}


# ----------------------------------------------------------------- presets


def test_param_names_order() -> None:
    assert PARAM_NAMES == ("m", "m_u", "m_v", "I_z", "I_r", "x_G", "y_G", "z_G", "K")


@pytest.mark.parametrize(("name", "expected"), [("table1", TABLE1), ("plausible", PLAUSIBLE)])
def test_preset_values(name: str, expected: dict[str, float]) -> None:
    p = preset(name)
    assert p is PRESETS[name]
    assert {n: getattr(p, n) for n in PARAM_NAMES} == expected  # exact, as printed
    assert p.to_array().tolist() == [expected[n] for n in PARAM_NAMES]


def test_presets_are_the_only_names() -> None:
    assert sorted(PRESETS) == ["plausible", "table1"]


def test_unknown_preset_names_field_and_value() -> None:
    with pytest.raises(ValueError, match=r"plant\.preset .*'table2'"):
        preset("table2")


def test_mass_matrix_of_table1() -> None:
    M = preset("table1").mass_matrix()
    expected = np.array(
        [[9.07e3 + 1.12e3, 0.0, 0.0], [0.0, 9.07e3 + 7.24e3, 0.0], [0.0, 0.0, 18.76e8 + 9.1]]
    )
    np.testing.assert_array_equal(M, expected)


def test_mass_matrix_with_offset_centre_of_gravity() -> None:
    p = preset("plausible").replace(x_G=2.0, y_G=-1.5)
    M = p.mass_matrix()
    m = 9.07e3
    assert M[1, 2] == M[2, 1] == m * 2.0
    assert M[0, 2] == M[2, 0] == -m * -1.5
    assert M[0, 1] == M[1, 0] == 0.0
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M)[0] > 0.0


def test_array_round_trip() -> None:
    p = preset("plausible").replace(x_G=0.5, y_G=-0.25)
    assert AirshipParams.from_array(p.to_array()) == p


def test_from_array_wrong_shape() -> None:
    with pytest.raises(ValueError, match=r"shape \(9,\), got \(8,\)"):
        AirshipParams.from_array(np.ones(8))


def test_params_are_frozen() -> None:
    p = preset("table1")
    with pytest.raises(AttributeError):
        p.m = 1.0  # type: ignore[misc]


def test_ints_are_stored_as_floats() -> None:
    p = AirshipParams(m=9070, m_u=1120, m_v=7240, I_z=18760, I_r=9, K=103000)
    assert all(type(getattr(p, n)) is float for n in PARAM_NAMES)


# ----------------------------------------------------------------- validation


def _table1(**changes: object) -> AirshipParams:
    return AirshipParams(**{**TABLE1, **changes})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "value", "bound"),
    [
        ("m", -3.0, "> 0"),
        ("m", 0.0, "> 0"),
        ("I_z", -1.0, "> 0"),
        ("K", 0.0, "> 0"),
        ("m_u", -1.0, ">= 0"),
        ("m_v", -0.5, ">= 0"),
        ("I_r", -9.1, ">= 0"),
    ],
)
def test_bounds_name_field_and_value(field: str, value: float, bound: str) -> None:
    pattern = rf"^AirshipParams\.{field} must be {bound}, got {value!r}$"
    with pytest.raises(ValueError, match=pattern):
        _table1(**{field: value})


def test_zero_added_mass_is_valid() -> None:
    p = _table1(m_u=0.0, m_v=0.0, I_r=0.0)
    assert p.m_u == p.m_v == p.I_r == 0.0


@pytest.mark.parametrize("field", PARAM_NAMES)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_names_field_and_value(field: str, value: float) -> None:
    with pytest.raises(
        ValueError, match=rf"^AirshipParams\.{field} must be finite, got {value!r}$"
    ):
        _table1(**{field: value})


@pytest.mark.parametrize("value", ["9070", None, True, [1.0]])
def test_wrong_type_names_field_and_value(value: object) -> None:
    with pytest.raises(TypeError, match=r"AirshipParams\.m must be a real number, got ") as info:
        _table1(m=value)
    assert str(info.value).endswith(repr(value))


@pytest.mark.parametrize(("field", "value"), [("x_G", 1.0e6), ("x_G", -1.0e6), ("y_G", 1.0e6)])
def test_mass_matrix_not_positive_definite(field: str, value: float) -> None:
    # With m = 9.07e3 and I_z + I_r = 1.876e9, M is singular at |x_G| = sqrt((m + m_v)
    # (I_z + I_r)) / m ~ 19.4 m; 1e6 m is far beyond.
    with pytest.raises(ValueError, match="not positive definite") as info:
        _table1(**{field: value})
    assert f"{field}={value!r}" in str(info.value)
    assert "\n" not in str(info.value)


def test_mass_matrix_just_positive_definite_is_accepted() -> None:
    m, m_v, inertia = 9.07e3, 7.24e3, 18.76e8 + 9.1
    limit = math.sqrt((m + m_v) * inertia) / m
    _table1(x_G=0.99 * limit)
    with pytest.raises(ValueError, match="not positive definite"):
        _table1(x_G=1.01 * limit)


def test_replace_validates() -> None:
    with pytest.raises(ValueError, match=r"AirshipParams\.m must be > 0, got -1\.0"):
        preset("table1").replace(m=-1.0)


# ----------------------------------------------------------------- uncertainty sampling


@pytest.mark.parametrize("fraction", [-0.1, 1.0, 1.5, math.nan])
def test_perturbed_rejects_bad_fraction(fraction: float) -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"uncertainty fraction must be in \[0, 1\), got "):
        preset("table1").perturbed(rng, fraction)


def test_perturbed_zero_fraction_is_nominal() -> None:
    p = preset("table1")
    assert p.perturbed(np.random.default_rng(3), 0.0) == p


@pytest.fixture(scope="module")
def many_draws() -> np.ndarray:
    """2000 runs of the yang2019 scenario (+-15 %), as relative errors, shape (2000, 9)."""
    sc = scenario_preset("yang2019")
    plants = draw_plants(sc, runs=2000, seed=12345)
    nominal = sc.params.to_array()
    nonzero = nominal != 0.0
    ratio = np.ones_like(plants)
    ratio[:, nonzero] = plants[:, nonzero] / nominal[nonzero]
    assert np.all(plants[:, ~nonzero] == 0.0)  # x_G = y_G = 0 stay 0 under a relative error
    return ratio - 1.0


def test_draws_within_15_percent(many_draws: np.ndarray) -> None:
    active = [PARAM_NAMES.index(n) for n in ("m", "m_u", "m_v", "I_z", "I_r", "z_G", "K")]
    delta = many_draws[:, active]
    assert np.all(np.abs(delta) <= 0.15 * (1 + 1e-12))
    # The draws fill the interval (uniform): 2000 draws leave no 1 % gap at either end.
    assert np.all(delta.min(axis=0) < -0.147)
    assert np.all(delta.max(axis=0) > 0.147)
    # Uniform on [-0.15, 0.15]: mean 0 (sd 0.087 / sqrt(2000) = 0.0019), variance 0.0075.
    np.testing.assert_allclose(delta.mean(axis=0), 0.0, atol=0.01)
    np.testing.assert_allclose(delta.var(axis=0), 0.15**2 / 3, rtol=0.1)


def test_draws_are_independent(many_draws: np.ndarray) -> None:
    active = [PARAM_NAMES.index(n) for n in ("m", "m_u", "m_v", "I_z", "I_r", "z_G", "K")]
    delta = many_draws[:, active]
    # Across parameters of one run: no common factor (sd of a correlation ~ 1/sqrt(2000)).
    corr = np.corrcoef(delta, rowvar=False)
    off = corr[~np.eye(len(active), dtype=bool)]
    assert np.max(np.abs(off)) < 0.1
    # Across consecutive runs (spawned streams): no carry-over.
    lag = [np.corrcoef(delta[:-1, j], delta[1:, j])[0, 1] for j in range(len(active))]
    assert np.max(np.abs(lag)) < 0.1
    # Every run draws a different error for each parameter.
    assert np.all(np.ptp(delta, axis=1) > 0.0)


def test_i_th_run_uses_i_th_spawned_stream() -> None:
    sc = scenario_preset("yang2019")
    plants = draw_plants(sc, runs=5, seed=1)
    children = np.random.SeedSequence(1).spawn(5)
    for i in range(5):
        expected = sc.params.perturbed(np.random.default_rng(children[i]), 0.15).to_array()
        assert np.array_equal(plants[i], expected)


@pytest.mark.parametrize("i", range(5))
def test_run_i_is_independent_of_batch_size(i: int) -> None:
    sc = scenario_preset("yang2019")
    assert np.array_equal(
        draw_plants(sc, runs=5, seed=1)[i], draw_plants(sc, runs=i + 1, seed=1)[i]
    )


def test_same_seed_same_draws_and_different_seeds_differ() -> None:
    sc = scenario_preset("yang2019")
    a = draw_plants(sc, runs=4, seed=7)
    assert np.array_equal(a, draw_plants(sc, runs=4, seed=7))
    b = draw_plants(sc, runs=4, seed=8)
    assert a.shape == b.shape == (4, 9)
    active = [PARAM_NAMES.index(n) for n in ("m", "m_u", "m_v", "I_z", "I_r", "z_G", "K")]
    assert np.all(a[:, active] != b[:, active])
    # Runs of one batch differ from each other.
    assert len({tuple(row) for row in a}) == 4


@pytest.mark.parametrize("name", ["yang2019", "yang2019-plausible"])
def test_nominal_draws_are_the_preset(name: str) -> None:
    sc = scenario_preset(name)
    plants = draw_plants(sc, runs=3, seed=5, nominal=True)
    expected = PRESETS[sc.plant_preset].to_array()
    assert np.array_equal(plants, np.tile(expected, (3, 1)))


def test_zero_uncertainty_draws_are_nominal() -> None:
    sc = scenario_preset("yang2019").with_changes(uncertainty=0.0)
    assert np.array_equal(draw_plants(sc, runs=2, seed=0), np.tile(sc.params.to_array(), (2, 1)))


def test_draws_follow_overrides() -> None:
    sc = scenario_preset("yang2019").with_changes(overrides=(("m", 1.0e4),))
    plants = draw_plants(sc, runs=200, seed=2)
    m = plants[:, PARAM_NAMES.index("m")]
    assert np.all((m >= 0.85e4) & (m <= 1.15e4))
    assert np.array_equal(draw_plants(sc, runs=1, seed=2, nominal=True)[0], sc.params.to_array())
    assert sc.params.m == 1.0e4


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"runs": 0, "seed": 0}, r"runs must be an integer >= 1, got 0"),
        ({"runs": True, "seed": 0}, r"runs must be an integer >= 1, got True"),
        ({"runs": 2.0, "seed": 0}, r"runs must be an integer >= 1, got 2\.0"),
        ({"runs": 1, "seed": -1}, r"seed must be an integer >= 0, got -1"),
        ({"runs": 1, "seed": 1.5}, r"seed must be an integer >= 0, got 1\.5"),
    ],
)
def test_draw_plants_rejects_bad_arguments(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        draw_plants(scenario_preset("yang2019"), **kwargs)  # type: ignore[arg-type]
