"""The compiled numerical kernels against NumPy."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.numerics import INT_POWER_MAX, cbrt_normal, exp_nonpositive, int_power

EPS = float(np.finfo(np.float64).eps)


@njit(cache=True)
def _exp_all(x: npt.NDArray[np.float64], out: npt.NDArray[np.float64]) -> None:
    for i in range(x.shape[0]):
        out[i] = exp_nonpositive(x[i])


def _exp(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    out = np.empty_like(x)
    _exp_all(np.ascontiguousarray(x, dtype=np.float64), out)
    return out


def test_exp_nonpositive_is_within_two_eps_of_numpy() -> None:
    """Over the whole normal range of exp(x <= 0): a dense grid, tiny |x| and random points."""
    rng = np.random.default_rng(11)
    x = -np.concatenate(
        [
            np.linspace(0.0, 708.0, 400_001),
            np.geomspace(1e-300, 1.0, 2_001),
            rng.uniform(0.0, 40.0, 200_000),  # the logit gaps a softmax meets
            np.log(2.0) * (np.arange(0, 1021) + 0.5),  # where the reduction switches n
        ]
    )
    got = _exp(x)
    ref = np.exp(x)
    rel = np.abs(got - ref) / ref
    assert rel.max() <= 2.0 * EPS, rel.max() / EPS
    assert np.mean(got == ref) > 0.5  # mostly bit-identical to libm, not merely close


def test_exp_nonpositive_edges() -> None:
    """exp(0) = 1 exactly; below -708 it holds at exp(-708); NaN stays NaN."""
    got = _exp(np.array([0.0, -0.0, -708.0, -709.0, -1e300, -math.inf, math.nan]))
    assert got[0] == 1.0
    assert got[1] == 1.0
    floor = math.exp(-708.0)
    assert abs(got[2] - floor) <= 2.0 * EPS * floor
    np.testing.assert_array_equal(got[3:6], got[2])
    assert math.isnan(got[6])


@njit(cache=True)
def _cbrt_all(x: npt.NDArray[np.float64], out: npt.NDArray[np.float64]) -> None:
    for i in range(x.shape[0]):
        out[i] = cbrt_normal(x[i])


@njit(cache=True)
def _int_power_all(
    y: npt.NDArray[np.float64], n: npt.NDArray[np.int64], out: npt.NDArray[np.float64]
) -> None:
    for i in range(y.shape[0]):
        out[i] = int_power(y[i], n[i])


def _cube_residual(y: float, x: float) -> Fraction:
    """``(y^3 - x) / (3 x)``, exactly: ``y``'s relative error as the cube root of ``x`` (to
    first order; the second-order term is about its square, below 1e-31)."""
    Y, X = Fraction(y), Fraction(x)
    return (Y * Y * Y - X) / (3 * X)


def test_cbrt_normal_is_within_one_ulp_of_the_exact_root_over_the_normal_range() -> None:
    """Log-uniform over every binade, dense in [1, 8), the extremes and exact cubes, against
    the exact root (rational arithmetic), not numpy's ``cbrt``: numpy's is the C library's
    on a CPU without its AVX-512 build (2.5 eps off here, an AMD EPYC with AVX2)."""
    rng = np.random.default_rng(5)
    tiny = float(np.finfo(np.float64).tiny)
    huge = float(np.finfo(np.float64).max)
    x = np.concatenate(
        [
            10.0 ** rng.uniform(-307.6, 308.2, 16_000),
            rng.uniform(1.0, 8.0, 8_000),
            [tiny, 2.0 * tiny, huge, np.nextafter(huge, 0.0), 1.0, 8.0, 27.0, 1e300, 1e-300],
        ]
    )
    got = np.empty_like(x)
    _cbrt_all(x, got)
    worst = 0.0
    nearest = 0
    for y, xv in zip(got.tolist(), x.tolist(), strict=True):
        r = _cube_residual(y, xv)
        worst = max(worst, abs(float(r)))
        # the float nearest the root makes the smallest |y^3 - x| of it and its neighbours
        below = _cube_residual(math.nextafter(y, 0.0), xv)
        above = _cube_residual(math.nextafter(y, math.inf), xv)
        nearest += abs(r) <= abs(below) and abs(r) <= abs(above)
    assert worst <= 1.01 * EPS, worst / EPS  # measured: 0.66 eps at most
    assert nearest / x.size > 0.85  # most are the correctly rounded root itself
    assert got[-5:-2].tolist() == [1.0, 2.0, 3.0]  # exact cubes stay exact


def test_int_power_matches_repeated_multiplication_and_its_edges() -> None:
    rng = np.random.default_rng(6)
    y = np.concatenate([rng.uniform(-3.0, 3.0, 20_000), [0.0, -0.0, 1.0, -1.0, 2.0]])
    n = np.concatenate([rng.integers(0, INT_POWER_MAX + 1, 20_000), [0, 3, 127, 64, 10]])
    got = np.empty_like(y)
    _int_power_all(y, n.astype(np.int64), got)
    ref = np.array([float(np.float64(a) ** int(k)) for a, k in zip(y, n, strict=True)])
    finite = np.isfinite(ref) & (np.abs(ref) > 1e-300)
    # square and multiply: a squaring doubles the relative error, so y^n carries up to about
    # n eps (a few eps for the NTSM's y^5 and y^1; libm's pow is within 1 ulp)
    err = np.abs(got[finite] - ref[finite]) / np.abs(ref[finite])
    assert np.all(err <= (n[finite] + 2) * EPS)
    small = finite & (n <= 7)
    assert np.all(np.abs(got[small] - ref[small]) <= 4 * EPS * np.abs(ref[small]))
    assert np.array_equal(np.isinf(got), np.isinf(ref))
    assert got[-5:].tolist() == [1.0, -0.0, 1.0, 1.0, 1024.0]  # 0^0 = 1, (-0)^3 = -0, exact
    assert math.copysign(1.0, got[-4]) == -1.0
