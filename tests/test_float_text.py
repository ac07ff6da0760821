"""The compiled ``%.17g`` table writer (stratoship.float_text) against Python's ``%``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from stratoship import float_text
from stratoship.float_text import format_table


def _python(table: np.ndarray) -> bytes:
    text = "".join(",".join("%.17g" % x for x in row) + "\n" for row in table.tolist())  # noqa: UP031 (the very format held to)
    return text.encode()


def _left_out(table: np.ndarray) -> int:
    """How many values the compiled code leaves to Python."""
    at = np.empty(float_text.MAX_LEFT, dtype=np.int64)
    index = np.empty(float_text.MAX_LEFT, dtype=np.int64)
    args = (float_text._HI, float_text._LO, float_text._G, float_text._EXACT, float_text._POW5)
    return int(float_text._format_rows(np.ascontiguousarray(table), *args, at, index)[2])


def _cases() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(20261224)
    n = 120_000
    bits = rng.integers(0, 2**63, n, dtype=np.uint64) | (
        rng.integers(0, 2, n, dtype=np.uint64) << np.uint64(63)
    )
    every = bits.view(np.float64)
    p10 = np.array([10.0**k for k in range(-323, 309)])
    with np.errstate(over="ignore"):
        near = np.concatenate([p10, np.nextafter(p10, 0), np.nextafter(p10, np.inf), -p10,
                               3 * p10, 5 * p10, 7.5 * p10])  # fmt: skip
    digits_17 = np.arange(10**16 - 2000, 10**16 + 2000, dtype=np.int64).astype(float)
    digits_18 = np.arange(10**17 - 160_000, 10**17 + 160_000, 16, dtype=np.int64).astype(float)
    edges = np.array([0.0, -0.0, 5e-324, -5e-324, 1.7976931348623157e308,
                      2.2250738585072014e-308, 2.225073858507201e-308, 0.5, 1.5, 2.5, 0.1, 0.01,
                      1e-4, 1e-5, 9.9999999999999995e-5, 1e16, 1e17, 9.999999999999999e16,
                      99999999999999999.0, 123456789012345678.0, 1e21, 1e22, 1e23, 2.0**53,
                      2.0**53 + 2, 1e-39, 1e-40, 3 * 2.0**-1074, 8.5440037453175304,
                      1738585.6552690144, -0.85899999999999999])  # fmt: skip
    return {
        "any bit pattern": every[np.isfinite(every)],
        "scaled normals": rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n),
        "few decimals": np.round(rng.uniform(-1e4, 1e4, n), int(rng.integers(0, 6))),
        "time steps": np.arange(30_001) * 0.01,
        "integers": rng.integers(-(10**17), 10**17, n).astype(float),
        "large integers": rng.integers(-(2**62), 2**62, n) * 2.0 ** rng.integers(0, 40, n),
        "powers of ten and neighbours": near[np.isfinite(near)],
        "subnormals": rng.integers(1, 2**52, n, dtype=np.uint64).view(np.float64),
        "ties at the 17th digit": (rng.integers(0, 2**40, n) + 0.5) / 2.0 ** rng.integers(0, 12, n),
        "17 and 18 digits": np.concatenate([digits_17, digits_18]),
        "edges": edges,
    }


@pytest.mark.parametrize("name", list(_cases()))
def test_the_bytes_of_pythons_percent_17g(name: str) -> None:
    values = _cases()[name]
    columns = 4 if values.size % 4 == 0 else 1
    table = values.reshape(-1, columns)
    assert format_table(table) == _python(table)
    # and the compiled code wrote them all itself (a value left to Python is rare)
    assert _left_out(table) == 0


def test_a_value_left_to_python_is_spliced_in_place(monkeypatch: pytest.MonkeyPatch) -> None:
    table = np.array([[1.5, -2.25e-7, 3.0], [4e20, 5.0, 6.125]])

    def leaving(values: np.ndarray, *args: Any) -> tuple[np.ndarray, int, int]:
        """The kernel's answer had it left values 1 and 3 (flat) to Python."""
        at, index = args[-2], args[-1]
        text = np.frombuffer(b"1.5,,3\n,5,6.125\n", dtype=np.uint8)
        at[:2], index[:2] = [4, 7], [1, 3]  # where their text goes, which values
        return text, text.size, 2

    monkeypatch.setattr(float_text, "_format_rows", leaving)
    assert format_table(table) == b"1.5,-2.2499999999999999e-07,3\n4e+20,5,6.125\n"
    assert format_table(table) == _python(table)


def test_what_it_does_not_write() -> None:
    assert format_table(np.array([[1.0, np.nan]])) is None
    assert format_table(np.array([[np.inf], [2.0]])) is None
    assert format_table(np.zeros((3, 0))) == b"\n\n\n"
    with pytest.raises(ValueError, match=r"values: expected a 2-D table, got shape \(3,\)"):
        format_table(np.zeros(3))
    # a non-contiguous or non-float64 table is the same as its float64 copy
    wide = np.arange(24, dtype=np.float32).reshape(4, 6)[:, ::2]
    assert format_table(wide) == _python(wide.astype(np.float64))
