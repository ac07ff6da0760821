"""The controller contract and the helpers the sliding-mode laws share.

A controller is a small frozen object. It is simulated by the compiled engine, which
receives it packed as a :class:`ControllerPack` (an integer kind and flat arrays of gains),
so one kernel runs every law without Python in the loop.

Every law computes an earth-frame acceleration command ``a`` (m/s^2, m/s^2, rad/s^2); the
engine maps it to the body force ``tau`` through the controller's nominal model
(spec decision "what a control law outputs"; docs/model.md)::

    tau = M_hat J^T (a - J_dot nu) + N_hat(nu)      MAP_MODEL   (SMC, NTSMC)
    tau = M_bar J^T (a - J_dot nu)                  MAP_INERTIA (FLS-FTSMC, M_bar = M_hat)
    tau = J^T (a - J_dot nu)                        MAP_IDENTITY (paper-literal, M_bar = I)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Final

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = [
    "GAINS_SIZE",
    "KIND_FLS_FTSMC",
    "KIND_NONE",
    "KIND_NTSMC",
    "KIND_SMC",
    "MAP_IDENTITY",
    "MAP_INERTIA",
    "MAP_MODEL",
    "N_FLS_INPUTS",
    "Controller",
    "ControllerPack",
    "NoControl",
    "diag3",
    "sig",
    "switch",
]

FloatArray = npt.NDArray[np.float64]

KIND_NONE: Final = 0
KIND_SMC: Final = 1
KIND_NTSMC: Final = 2
KIND_FLS_FTSMC: Final = 3

MAP_MODEL: Final = 0
MAP_INERTIA: Final = 1
MAP_IDENTITY: Final = 2

#: Length of the packed gain vector; layout in :class:`ControllerPack`.
GAINS_SIZE: Final = 17
#: The FLS input x = [e, e_dot, eta, eta_dot, eta_ddot] of (30).
N_FLS_INPUTS: Final = 15


@dataclass(frozen=True, slots=True)
class ControllerPack:
    """A controller packed for the compiled engine.

    Attributes
    ----------
    kind : int
        ``KIND_NONE``, ``KIND_SMC``, ``KIND_NTSMC`` or ``KIND_FLS_FTSMC``.
    gains : numpy.ndarray, shape (17,)
        ``[0:3]`` alpha or lambda, ``[3:6]`` rho or kappa, ``[6:9]`` gamma (SMC), ``[9]`` p,
        ``[10]`` q, ``[11:14]`` boundary-layer widths (0 = sign()), ``[14]`` Gamma_W,
        ``[15]`` beta_W, ``[16]`` force mapping (``MAP_*``).
    centres : numpy.ndarray, shape (n_rules, 15)
        FLS rule centres in normalised input units (empty for other laws).
    inv_width : numpy.ndarray, shape (n_rules, 15)
        Reciprocal Gaussian widths ``1 / b_jl`` in normalised units.
    in_scale : numpy.ndarray, shape (15,)
        Reciprocal input scales: the FLS sees ``x_j * in_scale_j``.
    theta0 : numpy.ndarray, shape (n_rules, 3)
        Initial FLS weights Theta.
    """

    kind: int
    gains: FloatArray
    centres: FloatArray
    inv_width: FloatArray
    in_scale: FloatArray
    theta0: FloatArray

    @staticmethod
    def empty_fls() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """FLS arrays of a law that has no approximator (zero rules)."""
        return (
            np.zeros((0, N_FLS_INPUTS)),
            np.zeros((0, N_FLS_INPUTS)),
            np.ones(N_FLS_INPUTS),
            np.zeros((0, 3)),
        )


class Controller:
    """Base of the control laws: a frozen, validated object that packs itself."""

    name: ClassVar[str] = ""

    def pack(self) -> ControllerPack:
        """Pack the law for the compiled engine."""
        raise NotImplementedError

    def gains_dict(self) -> dict[str, object]:
        """The law's gains as plain values, for scenario files (see :mod:`stratoship.scenario`)."""
        raise NotImplementedError


@dataclass(frozen=True, slots=True)
class NoControl(Controller):
    """Zero force: ``tau = 0`` (open loop)."""

    name: ClassVar[str] = "none"

    def pack(self) -> ControllerPack:
        centres, inv_width, in_scale, theta0 = ControllerPack.empty_fls()
        return ControllerPack(KIND_NONE, np.zeros(GAINS_SIZE), centres, inv_width, in_scale, theta0)

    def gains_dict(self) -> dict[str, object]:
        return {}


def diag3(
    field: str, value: float | Sequence[float], *, positive: bool = True
) -> tuple[float, ...]:
    """Validate a diagonal gain given as a scalar or three values.

    Parameters
    ----------
    field : str
        Name used in error messages, e.g. ``"controller.rho"``.
    value : float or sequence of 3 floats
        The diagonal; a scalar is repeated on the three axes.
    positive : bool
        Require every entry > 0 (otherwise >= 0).

    Returns
    -------
    tuple of 3 floats

    Raises
    ------
    ValueError
        On a wrong length, a non-finite value or a violated bound.
    """
    if isinstance(value, bool):
        raise ValueError(f"{field} must be a number or 3 numbers, got {value!r}")
    if isinstance(value, int | float):
        values: tuple[float, ...] = (float(value),) * 3
    else:
        try:
            values = tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"{field} must be a number or 3 numbers, got {value!r}") from None
        if len(values) != 3:
            raise ValueError(f"{field} must have 3 values, got {len(values)}: {list(values)}")
    for v in values:
        if not math.isfinite(v) or (v <= 0.0 if positive else v < 0.0):
            bound = "> 0" if positive else ">= 0"
            raise ValueError(f"{field} must be finite and {bound}, got {list(values)}")
    return values


@njit(cache=True, inline="always")
def sig(x: float, k: float) -> float:
    """``sig(x)^k = sign(x) |x|^k``: the real, odd power used by (18) and (23).

    Exact at zero (returns 0.0) and sign-correct for negative ``x``.
    """
    if x > 0.0:
        return float(x**k)
    if x < 0.0:
        return -float((-x) ** k)
    return 0.0


@njit(cache=True, inline="always")
def switch(s: float, phi: float) -> float:
    """The switching function: ``sign(s)`` if ``phi == 0``, else the boundary layer sat(s/phi)."""
    if phi > 0.0:
        z = s / phi
        if z > 1.0:
            return 1.0
        if z < -1.0:
            return -1.0
        return z
    # sign(s) as a select, not a branch: s changes sign at random in the sliding phase and a
    # branch would be mispredicted half the time (sign(+-0) = 0, sign(NaN) = NaN, as NumPy)
    return math.copysign(1.0, s) if s != 0.0 and s == s else s * 0.0
