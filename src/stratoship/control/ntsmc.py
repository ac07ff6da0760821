"""Nonsingular terminal sliding mode control, (18)-(28)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Final

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.control.base import (
    GAINS_SIZE,
    KIND_NTSMC,
    MAP_MODEL,
    Controller,
    ControllerPack,
    diag3,
    switch,
)
from stratoship.numerics import INT_POWER_MAX, int_power

__all__ = ["NTSMC", "Q_MAX", "finite_time", "ntsmc_axis", "ntsmc_axis_root", "validate_pq"]

#: The largest q the engine takes (its integer powers go up to 2 q - 1 <= INT_POWER_MAX).
Q_MAX: Final = (INT_POWER_MAX + 1) // 2


def validate_pq(p: int, q: int) -> None:
    """Check the NTSM exponents: p and q positive odd integers with 1 < p/q < 2.

    Raises
    ------
    ValueError
        Naming the field and the value.
    """
    for field, value in (("p", p), ("q", q)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"controller.{field} must be an integer, got {value!r}")
        if value <= 0 or value % 2 == 0:
            raise ValueError(f"controller.{field} must be a positive odd integer, got {value!r}")
    if not (1.0 < p / q < 2.0):
        raise ValueError(f"controller.p / controller.q must be in (1, 2), got p={p}, q={q}")
    if q > Q_MAX:
        raise ValueError(f"controller.q must be <= {Q_MAX}, got {q!r}")


@dataclass(frozen=True, slots=True, init=False)
class NTSMC(Controller):
    """Nonsingular terminal sliding mode controller, (18) and (23).

    ``s = e + lambda^-1 sig(e_dot)^(p/q)``;
    ``a = -(q/p) lambda sig(e_dot)^(2 - p/q) - kappa sign(s)``, mapped to the body force
    through the nominal model (which supplies the paper's ``-f``).

    Parameters
    ----------
    lam : float or 3 floats
        Surface gain lambda (> 0). Paper (Section 4.2): diag(2, 4, 2).
    kappa : float or 3 floats
        Switching gain, m/s^2 (rad/s^2 on yaw) (> 0). Paper: diag(5, 5, 5).
    p, q : int
        Positive odd integers with 1 < p/q < 2. Paper: p = 5, q = 3.
    boundary_layer : float or 3 floats
        sat(s / phi) instead of sign(s) where > 0; 0 keeps sign().
    """

    name: ClassVar[str] = "ntsmc"
    lam: tuple[float, ...]
    kappa: tuple[float, ...]
    p: int
    q: int
    boundary_layer: tuple[float, ...]

    def __init__(
        self,
        *,
        lam: float | Sequence[float] = (2.0, 4.0, 2.0),
        kappa: float | Sequence[float] = (5.0, 5.0, 5.0),
        p: int = 5,
        q: int = 3,
        boundary_layer: float | Sequence[float] = 0.0,
    ) -> None:
        validate_pq(p, q)
        object.__setattr__(self, "lam", diag3("controller.lam", lam))
        object.__setattr__(self, "kappa", diag3("controller.kappa", kappa))
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "q", q)
        object.__setattr__(
            self,
            "boundary_layer",
            diag3("controller.boundary_layer", boundary_layer, positive=False),
        )

    def _pack_gains(self, mapping: int) -> npt.NDArray[np.float64]:
        gains = np.zeros(GAINS_SIZE)
        gains[0:3] = self.lam
        gains[3:6] = self.kappa
        gains[9] = self.p
        gains[10] = self.q
        gains[11:14] = self.boundary_layer
        gains[16] = mapping
        return gains

    def pack(self) -> ControllerPack:
        return ControllerPack(KIND_NTSMC, self._pack_gains(MAP_MODEL), *ControllerPack.empty_fls())

    def gains_dict(self) -> dict[str, object]:
        return {
            "lam": list(self.lam),
            "kappa": list(self.kappa),
            "p": self.p,
            "q": self.q,
            "boundary_layer": list(self.boundary_layer),
        }


@njit(cache=True, inline="always")
def ntsmc_axis(
    e: float, e_dot: float, lam: float, kappa: float, p: int, q: int, phi: float
) -> tuple[float, float]:
    """One axis of the NTSMC: surface (18) and the acceleration command of (23) without ``-f``.

    Parameters
    ----------
    e, e_dot : float
        Error and its rate.
    lam, kappa : float
        Surface and switching gains of this axis.
    p, q : int
        The NTSM exponents (odd, 1 < p/q < 2, ``q <= Q_MAX``).
    phi : float
        Boundary-layer width (0 = sign()).

    Returns
    -------
    tuple of float
        ``(a, s)``.
    """
    return ntsmc_axis_root(e, e_dot, abs(e_dot) ** (1.0 / q), lam, kappa, p, q, phi)


@njit(cache=True, inline="always")
def ntsmc_axis_root(
    e: float, e_dot: float, y: float, lam: float, kappa: float, p: int, q: int, phi: float
) -> tuple[float, float]:
    """:func:`ntsmc_axis` given the root ``y = |e_dot|^(1/q)`` (which the engine computes).

    Both odd powers come from one root: ``|e_dot|^(p/q) = y^p`` and
    ``|e_dot|^(2 - p/q) = y^(2q - p)`` (integer powers, :func:`int_power`; ``p < 2q``).
    """
    # copysign, not a branch on the sign of e_dot (which chatters in the sliding phase)
    pow_pq = math.copysign(int_power(y, p), e_dot)
    pow_2pq = math.copysign(int_power(y, 2 * q - p), e_dot)
    s = e + pow_pq / lam
    a = -(q / p) * lam * pow_2pq - kappa * switch(s, phi)
    return a, s


def finite_time(e_reach: float, lam: float, p: int, q: int) -> float:
    """Time to reach zero error on the surface s = 0, formula (28).

    ``t_s = p / (p - q) * lambda^(-q/p) * |e(t_r)|^(1 - q/p)``

    Parameters
    ----------
    e_reach : float
        Error when s reaches zero, ``e_i(t_r)``.
    lam : float
        Surface gain of the axis.
    p, q : int
        NTSM exponents.

    Returns
    -------
    float
        Seconds.
    """
    return (
        p / (p - q) * lam ** (-q / p) * abs(e_reach) ** (1.0 - q / p)
        if math.isfinite(e_reach)
        else math.nan
    )
