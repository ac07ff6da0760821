"""The compiled numerical kernels against NumPy."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.numerics import exp_nonpositive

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
