"""Small compiled numerical kernels that the inner loop needs and libm does not give fast.

``exp_nonpositive`` is ``exp`` written as plain arithmetic (no library call), so LLVM can
vectorise a loop of them: the fuzzy basis takes eight per controller sample, and a loop of
eight costs about half what eight ``math.exp`` calls do (23 against 42 ns, measured).

The algorithm is the textbook one (Cody and Waite reduction, then a polynomial):
``x = n ln2 + r`` with ``n`` the nearest integer to ``x / ln2`` and ``|r| <= ln2 / 2``;
``exp(r)`` by its Taylor series to ``r^13`` (truncation ``r^14 / 14! < 5e-18``), evaluated
by Estrin's scheme (four dependent multiply-adds instead of Horner's thirteen: the basis
sits on the critical path of every controller sample); ``2^n`` built directly in the
exponent field. The integer ``n`` comes from the "magic number"
rounding ``t = x / ln2 + 1.5 * 2^52``, whose low mantissa bits hold ``n``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final, cast

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["INT_POWER_MAX", "cbrt_normal", "exp_nonpositive", "int_power"]

_LOG2E: Final = 1.4426950408889634  # 1 / ln 2
# ln 2 split in two (Cody and Waite): _LN2_HI has 32 significant bits, so n * _LN2_HI is
# exact for |n| < 2^21 and the reduction x - n ln 2 loses nothing.
_LN2_HI: Final = 6.93147180369123816490e-01
_LN2_LO: Final = 1.90821492927058770002e-10
_ROUND: Final = 6755399441055744.0  # 1.5 * 2^52: t = y + _ROUND rounds y to an integer
_ROUND_BITS: Final = int(np.array(_ROUND).view(np.int64))
_EXP_FLOOR: Final = -708.0  # exp(-708) = 3.3e-308 is still a normal number


def _float_bits_typing(typingctx: Any, x: Any) -> Any:
    if x != types.float64:
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


def _bits_float_typing(typingctx: Any, i: Any) -> Any:
    if i != types.int64:
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


#: The IEEE 754 bits of a float64 as an int64 (a bit cast, no conversion); compiled code only.
_float_bits = cast(Callable[[float], int], intrinsic(_float_bits_typing))
#: The float64 whose IEEE 754 bits are the int64 given (a bit cast); compiled code only.
_bits_float = cast(Callable[[int], float], intrinsic(_bits_float_typing))


@njit(cache=True, inline="always")
def exp_nonpositive(x: float) -> float:
    """``exp(x)`` for ``x <= 0``, relative error below 2 eps (4.4e-16); branch-free.

    Parameters
    ----------
    x : float
        Exponent, ``<= 0`` (the shifted logits of a softmax). Below -708 the result is
        held at ``exp(-708) = 3.3e-308`` (instead of decaying through the subnormals to 0),
        which is below any weight a sum that contains ``exp(0) = 1`` can resolve. NaN
        gives NaN.

    Returns
    -------
    float
        ``exp(x)``, in ``[3.3e-308, 1]``.
    """
    x = x if x > _EXP_FLOOR else (x if x != x else _EXP_FLOOR)
    t = x * _LOG2E + _ROUND
    n = t - _ROUND  # nearest integer to x / ln 2, in [-1022, 0]
    r = (x - n * _LN2_HI) - n * _LN2_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    p01 = 1.0 + r
    p23 = 1.0 / 2.0 + r * (1.0 / 6.0)
    p45 = 1.0 / 24.0 + r * (1.0 / 120.0)
    p67 = 1.0 / 720.0 + r * (1.0 / 5040.0)
    p89 = 1.0 / 40320.0 + r * (1.0 / 362880.0)
    p1011 = 1.0 / 3628800.0 + r * (1.0 / 39916800.0)
    p1213 = 1.0 / 479001600.0 + r * (1.0 / 6227020800.0)
    q0 = p01 + r2 * p23
    q1 = p45 + r2 * p67
    q2 = p89 + r2 * p1011
    o0 = q0 + r4 * q1
    o1 = q2 + r4 * p1213
    p = o0 + r8 * o1
    two_n = _bits_float((_float_bits(t) - _ROUND_BITS + 1023) << 52)
    return p * two_n


_ONE_BITS: Final = 4607182418800017408.0  # the bits of 1.0 (1023 * 2^52), as a float


@njit(cache=True, inline="always")
def cbrt_normal(x: float) -> float:
    """The cube root of a positive normal float, relative error about 1 eps; branch-free.

    Parameters
    ----------
    x : float
        A positive normal number (``2.2e-308 <= x < inf``). Zero, subnormals, infinity and
        NaN give garbage: the caller routes them to ``x ** (1 / 3)``.

    Returns
    -------
    float
        ``x^(1/3)``.

    Notes
    -----
    ``w = x^(-1/3)`` first, from the bits: a float's bits are close to an affine function
    of its base-2 logarithm, so ``bits(w) ~ bits(1) - (bits(x) - bits(1)) / 3`` is within 9 %.
    Five Newton steps on ``w^-3 = x``, ``w <- (4/3) w - (x/3) w^4`` (no division; the error
    squares each step: 9e-2, 2e-2, 4e-4, 5e-7, 7e-13, below eps), then ``y = x w^2`` and one
    Newton step on ``y^3 = x`` itself, ``y <- y - (y - x / y^2) / 3``, for the last bits.
    """
    w = _bits_float(int(_ONE_BITS - (float(_float_bits(x)) - _ONE_BITS) * (1.0 / 3.0)))
    # five Newton steps w <- (4/3) w - (x/3) w^4, unrolled (LLVM vectorises innermost loops
    # only), four operations deep each; every product stays within x^(-2/3) .. x^(2/3)
    w = w * (4.0 / 3.0) - ((x * w) * w) * ((w * w) * (1.0 / 3.0))
    w = w * (4.0 / 3.0) - ((x * w) * w) * ((w * w) * (1.0 / 3.0))
    w = w * (4.0 / 3.0) - ((x * w) * w) * ((w * w) * (1.0 / 3.0))
    w = w * (4.0 / 3.0) - ((x * w) * w) * ((w * w) * (1.0 / 3.0))
    w = w * (4.0 / 3.0) - ((x * w) * w) * ((w * w) * (1.0 / 3.0))
    y = x * (w * w)
    return y - (y - x / (y * y)) * (1.0 / 3.0)


#: The largest exponent :func:`int_power` takes.
INT_POWER_MAX: Final = 127


@njit(cache=True, inline="always")
def int_power(y: float, n: int) -> float:
    """``y ** n`` for an integer ``0 <= n <= 127``, by square and multiply; branch-free.

    Seven fixed steps over the bits of ``n`` (selects, no loop), so a loop of them over
    many ``y`` vectorises; numba's own ``y ** n`` loops over the bits, which keeps LLVM from
    vectorising the loop around it. ``y^5 = y (y^2)^2``: three roundings, not four.

    Parameters
    ----------
    y : float
        Base.
    n : int
        Exponent, ``0 <= n <= INT_POWER_MAX`` (the caller checks).

    Returns
    -------
    float
        ``y^n`` (``y^0 = 1``).
    """
    out = 1.0
    b = y
    out = out * b if n & 1 else out
    b = b * b
    out = out * b if n & 2 else out
    b = b * b
    out = out * b if n & 4 else out
    b = b * b
    out = out * b if n & 8 else out
    b = b * b
    out = out * b if n & 16 else out
    b = b * b
    out = out * b if n & 32 else out
    b = b * b
    return out * b if n & 64 else out
