"""A table of floats as CSV text, ``"%.17g"`` for every value, compiled.

Python formats a float with ``"%.17g" % x`` in about half a microsecond; a 300 s trajectory
(30,001 rows of 31 values) took 0.43-0.6 s of a warm ``stratoship simulate`` (a fifth of
it) that way. :func:`format_table` writes the same bytes, 17 significant digits correctly
rounded from the value's exact binary expansion, as C's ``printf`` and Python's ``%``
do, in compiled code.

The method (the fixed-precision half of Grisu and Ryu-printf, with an exactness check):
a double is ``x = m 2^e`` (``m`` an integer, normalised to ``2^52 <= m < 2^53``); with
``E`` its decimal exponent, the 17 digits are ``round(x 10^q)`` for ``q = 16 - E``.
``10^q`` is held as a 128-bit integer ``c = floor(10^q 2^g)`` (a table built with Python's
exact integers), so ``m c``, a 181-bit product in three 64-bit words, is ``x 10^q 2^g`` to
less than ``m`` units of its last place.

* Where ``10^q 2^g`` is an integer (``0 <= q <= 55``: ``5^q`` has at most 128 bits; every
  value from ``1e-39`` to ``1e17``, the time column among them) ``m c`` is exact, and a
  tie rounds to even, as ``printf`` does. So where ``x`` is a multiple of ``10^-q``
  (``q < 0``: an integer above ``1e17``, ``5^-q`` dividing ``m``), computed exactly as
  ``(m / 5^-q) 2^(e + q)``.
* Elsewhere the true product lies in ``[m c, m c + m)``: where both ends round to the same
  integer (half up: no such ``x 10^q`` is a tie, as ``5^-q`` or ``5^q`` would have to
  divide a number below ``2^53``), that is the result; where they do not (within ``2^-70``
  of a half, or by a power of ten where the digit count is at stake) the value is left to
  Python's ``%``, spliced into the text. None was left in the tests' 8 million values.

An estimate of ``E`` one off (``log10``) is detected (a result that is not 17 digits) and
corrected. The text around the digits follows ``%g``: trailing zeros dropped, the exponent
form (``1.5e-05``, ``1e+17``) for ``E < -4`` or ``E >= 17``, a ``-`` for a negative value
(``-0`` for negative zero).

tests/test_float_text.py holds it to Python's ``%`` on random bit patterns over the
whole range, subnormals, powers of ten and their neighbours, ties, and integers.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = ["MAX_LEFT", "compile_now", "format_table"]

_Q_MIN: Final = -300  # 10^q for q in [_Q_MIN, _Q_MAX]: every double's 16 - E, and one more
_Q_MAX: Final = 345
_U64: Final = (1 << 64) - 1


def _powers_of_ten() -> tuple[npt.NDArray[np.uint64], npt.NDArray[np.uint64],
                              npt.NDArray[np.int64], npt.NDArray[np.bool_]]:  # fmt: skip
    """``10^q = (hi 2^64 + lo) 2^-g`` with ``2^127 <= hi 2^64 + lo < 2^128`` (truncated),
    and whether that is exact, for q in [_Q_MIN, _Q_MAX] (Python's exact integers)."""
    n = _Q_MAX - _Q_MIN + 1
    hi = np.zeros(n, dtype=np.uint64)
    lo = np.zeros(n, dtype=np.uint64)
    g = np.zeros(n, dtype=np.int64)
    exact = np.zeros(n, dtype=np.bool_)
    for i, q in enumerate(range(_Q_MIN, _Q_MAX + 1)):
        num, den = (10**q, 1) if q >= 0 else (1, 10**-q)
        # g with 2^127 <= num 2^g / den < 2^128
        shift = 127 - (num.bit_length() - den.bit_length())
        while True:
            top, bottom = (num << shift, den) if shift >= 0 else (num, den << -shift)
            c, rest = divmod(top, bottom)
            if c < 1 << 127:
                shift += 1
            elif c >= 1 << 128:
                shift -= 1
            else:
                break
        hi[i], lo[i], g[i], exact[i] = c >> 64, c & _U64, shift, rest == 0
    return hi, lo, g, exact


_HI, _LO, _G, _EXACT = _powers_of_ten()
_POW5: Final = np.array([5**a for a in range(23)], dtype=np.uint64)  # 5^22 < 2^53


@njit(cache=True)
def _mul_64(a: np.uint64, b: np.uint64) -> tuple[np.uint64, np.uint64]:
    """``a b`` as (low, high) 64-bit words."""
    mask = np.uint64(0xFFFFFFFF)
    n32 = np.uint64(32)
    a_lo, a_hi, b_lo, b_hi = a & mask, a >> n32, b & mask, b >> n32
    ll, lh, hl, hh = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    mid = (ll >> n32) + (lh & mask) + (hl & mask)
    low = (ll & mask) | ((mid & mask) << n32)
    high = hh + (lh >> n32) + (hl >> n32) + (mid >> n32)
    return low, high


@njit(cache=True)
def _split(w2: np.uint64, w1: np.uint64, w0: np.uint64, s: int) -> tuple[np.uint64, bool, bool]:
    """``P = w2 2^128 + w1 2^64 + w0`` cut at bit ``s`` (64 < s < 192): the integer part
    ``floor(P 2^-s)`` (below 2^64), whether the fraction is at least one half, and whether it
    is more than exactly one half or zero (any bit below the half's)."""
    one = np.uint64(1)
    zero = np.uint64(0)
    if s >= 128:
        whole = w2 >> np.uint64(s - 128)
    else:
        t = np.uint64(s - 64)
        whole = (w2 << (np.uint64(64) - t)) | (w1 >> t)
    h = s - 1  # the half's bit
    if h >= 128:
        p = np.uint64(h - 128)
        half = (w2 >> p) & one
        below = (w2 & ((one << p) - one)) != zero or w1 != zero or w0 != zero
    else:
        p = np.uint64(h - 64)
        half = (w1 >> p) & one
        below = (w1 & ((one << p) - one)) != zero or w0 != zero
    return whole, half == one, below


@njit(cache=True)
def _digits17(
    m: np.uint64, e: int, e10: int, hi: npt.NDArray[np.uint64], lo: npt.NDArray[np.uint64],
    g: npt.NDArray[np.int64], exact: npt.NDArray[np.bool_], pow5: npt.NDArray[np.uint64],
) -> tuple[np.uint64, int, int]:  # fmt: skip
    """The 17 digits of ``m 2^e`` (``2^52 <= m < 2^53``) as an integer and its decimal
    exponent, from an estimate ``e10`` at most one off; status 0, or 1 where this cannot
    tell."""
    lower = np.uint64(10**16)
    upper = np.uint64(10**17)
    one = np.uint64(1)
    zero = np.uint64(0)
    for _ in range(4):
        q = 16 - e10
        i = q - _Q_MIN
        if i < 0 or i >= hi.shape[0]:
            return zero, e10, 1
        a = -q
        known = bool(exact[i])  # whole, half, below are the value's own
        whole, half, below = zero, False, False
        w0, w1, w2, s = zero, zero, zero, 0
        if 0 < a < pow5.shape[0] and m % pow5[a] == zero and e >= a:
            # x divisible by 10^a: x 10^q is the integer (m / 5^a) 2^(e - a)
            base, shift = m // pow5[a], e - a
            if shift >= 63 or base >= (one << np.uint64(63 - shift)):
                e10 += 1  # at least 2^63: above 10^17
                continue
            whole, known = base << np.uint64(shift), True
        else:
            a0, a1 = _mul_64(m, lo[i])
            b0, b1 = _mul_64(m, hi[i])
            w0 = a0
            w1 = a1 + b0
            w2 = b1 + (one if w1 < a1 else zero)
            s = int(g[i]) - e
            if s <= 64 or s >= 192:
                return zero, e10, 1
            whole, half, below = _split(w2, w1, w0, s)
        if known:  # round half to even
            if whole < lower:
                e10 -= 1
                continue
            if whole >= upper:
                e10 += 1
                continue
            rounded = whole + (one if half and (below or (whole & one) == one) else zero)
        else:
            # the value lies in [m c, m c + m): both ends must round alike (half up: no
            # value here is a tie, module docstring)
            v0 = w0 + m
            v1 = w1 + (one if v0 < w0 else zero)
            v2 = w2 + (one if v1 < w1 else zero)
            whole_2, half_2, _ = _split(v2, v1, v0, s)
            rounded = whole + (one if half else zero)
            if rounded != whole_2 + (one if half_2 else zero):
                return zero, e10, 1
            if rounded < lower:
                e10 -= 1
                continue
            if rounded > upper:
                e10 += 1
                continue
            if rounded == lower and whole < lower:  # 10^16 - 1/2 <= x 10^q < 10^16 + 1/2
                if whole_2 < lower:
                    e10 -= 1
                    continue
                return zero, e10, 1
        if rounded == upper:
            return lower, e10 + 1, 0
        return rounded, e10, 0
    return zero, e10, 1


@njit(cache=True)
def _put_float(
    out: npt.NDArray[np.uint8], at: int, bits: np.uint64, x: float,
    hi: npt.NDArray[np.uint64], lo: npt.NDArray[np.uint64], g: npt.NDArray[np.int64],
    exact: npt.NDArray[np.bool_], pow5: npt.NDArray[np.uint64], digits: npt.NDArray[np.uint8],
) -> int:  # fmt: skip
    """Write ``"%.17g" % x`` at ``out[at:]``; the new end, or -1 where this cannot tell."""
    one = np.uint64(1)
    if bits >> np.uint64(63) == one:
        out[at] = 45  # '-'
        at += 1
    biased = int((bits >> np.uint64(52)) & np.uint64(0x7FF))
    m = bits & np.uint64(0xFFFFFFFFFFFFF)
    if biased == 0x7FF:
        return -1  # inf or nan: not here
    if biased == 0:
        if m == np.uint64(0):
            out[at] = 48  # '0'
            return at + 1
        e = -1074
        while m < np.uint64(1 << 52):  # a subnormal, normalised
            m <<= one
            e -= 1
    else:
        m |= np.uint64(1 << 52)
        e = biased - 1075
    e10 = math.floor(math.log10(abs(x)))
    whole, e10, status = _digits17(m, e, e10, hi, lo, g, exact, pow5)
    if status != 0:
        return -1
    ten = np.uint64(10)
    for k in range(16, -1, -1):  # the 17 digits, most significant first
        digits[k] = np.uint8(48 + int(whole % ten))
        whole //= ten
    n = 17
    while n > 1 and digits[n - 1] == 48:
        n -= 1
    if e10 < -4 or e10 >= 17:  # d.ddde+XX
        out[at] = digits[0]
        at += 1
        if n > 1:
            out[at] = 46  # '.'
            at += 1
            for k in range(1, n):
                out[at] = digits[k]
                at += 1
        out[at] = 101  # 'e'
        out[at + 1] = 45 if e10 < 0 else 43  # '-' or '+'
        at += 2
        a = -e10 if e10 < 0 else e10
        if a >= 100:
            out[at] = 48 + a // 100
            at += 1
        out[at] = 48 + (a // 10) % 10
        out[at + 1] = 48 + a % 10
        return at + 2
    point = e10 + 1  # digits before the decimal point
    if point <= 0:  # 0.000ddd
        out[at] = 48
        out[at + 1] = 46
        at += 2
        for _ in range(-point):
            out[at] = 48
            at += 1
        for k in range(n):
            out[at] = digits[k]
            at += 1
        return at
    for k in range(max(n, point)):
        if k == point:
            out[at] = 46
            at += 1
        out[at] = digits[k] if k < n else 48
        at += 1
    return at


@njit(cache=True)
def _format_rows(
    values: npt.NDArray[np.float64], hi: npt.NDArray[np.uint64], lo: npt.NDArray[np.uint64],
    g: npt.NDArray[np.int64], exact: npt.NDArray[np.bool_], pow5: npt.NDArray[np.uint64],
    left_at: npt.NDArray[np.int64], left_index: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.uint8], int, int]:  # fmt: skip
    """The table's text; the values it leaves out (where their text goes, their flat index)
    in ``left_at`` and ``left_index``. Returns the text, its length and the count left
    out, or -1 for the count where more than ``left_at`` holds are left out."""
    rows, cols = values.shape
    out = np.empty(rows * (cols * 25 + 1), dtype=np.uint8)
    bits = values.reshape(rows * cols).view(np.uint64)
    digits = np.empty(17, dtype=np.uint8)
    at = 0
    n_left = 0
    for i in range(rows):
        for j in range(cols):
            if j > 0:
                out[at] = 44  # ','
                at += 1
            k = i * cols + j
            end = _put_float(out, at, bits[k], values[i, j], hi, lo, g, exact, pow5, digits)
            if end < 0:
                if n_left == left_at.shape[0]:
                    return out, at, -1
                left_at[n_left] = at
                left_index[n_left] = k
                n_left += 1
            else:
                at = end
        out[at] = 10  # '\n'
        at += 1
    return out, at, n_left


#: Values :func:`format_table` may leave to Python before it gives the whole table up.
MAX_LEFT: Final = 4096


def format_table(values: npt.NDArray[np.float64]) -> bytes | None:
    """The rows of ``values`` as CSV text: ``"%.17g"`` per value, ``,`` between, ``\\n``
    after each row. The few values the compiled code cannot round (module docstring) are
    formatted by Python's ``%``; None (for the caller to format the table in Python) where
    a value is not finite or more than :data:`MAX_LEFT` are.

    Parameters
    ----------
    values : numpy.ndarray of float64, shape (rows, columns)

    Returns
    -------
    bytes or None
        ASCII, exactly ``"".join(",".join("%.17g" % x for x in row) + "\\n" for row in
        values)``.
    """
    table = np.ascontiguousarray(values, dtype=np.float64)
    if table.ndim != 2:
        raise ValueError(f"values: expected a 2-D table, got shape {table.shape}")
    if table.size == 0:
        return b"\n" * int(table.shape[0])
    if not bool(np.all(np.isfinite(table))):
        return None
    left_at = np.empty(MAX_LEFT, dtype=np.int64)
    left_index = np.empty(MAX_LEFT, dtype=np.int64)
    out, end, n_left = _format_rows(table, _HI, _LO, _G, _EXACT, _POW5, left_at, left_index)
    if n_left < 0:
        return None
    text: bytes = out[:end].tobytes()
    if n_left == 0:
        return text
    flat = table.reshape(-1)
    pieces, start = [], 0
    for at, k in zip(left_at[:n_left].tolist(), left_index[:n_left].tolist(), strict=True):
        pieces += [text[start:at], b"%.17g" % float(flat[k])]
        start = at
    pieces.append(text[start:])
    return b"".join(pieces)


def compile_now() -> None:
    """Compile (or load from numba's cache) the kernel of :func:`format_table`: a few
    seconds once, which the first ``stratoship simulate`` spends in its compile helper."""
    format_table(np.zeros((1, 1)))
