"""Linear sliding mode control, (11)-(13)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from stratoship.control.base import (
    GAINS_SIZE,
    KIND_SMC,
    MAP_MODEL,
    Controller,
    ControllerPack,
    diag3,
    switch,
)

__all__ = ["SMC", "smc_axis"]


@dataclass(frozen=True, slots=True, init=False)
class SMC(Controller):
    """Sliding mode controller of (11)-(13) with the reaching law (12).

    ``s = e_dot + alpha e`` and ``s_dot = -rho s - gamma sign(s)`` give the earth-frame
    acceleration command ``a = -alpha e_dot - rho s - gamma sign(s)``, mapped to the body
    force through the nominal model.

    Parameters
    ----------
    alpha : float or 3 floats
        Sliding-surface slope, 1/s (> 0). Not given by the paper; the default 0.05 1/s is
        the project's choice (settling in ~150 s, as Fig. 4; docs/reproduction.md).
    rho : float or 3 floats
        Proportional reaching gain, 1/s (> 0). Paper: diag(1.5, 3, 12).
    gamma : float or 3 floats
        Switching gain, m/s^2 (rad/s^2 on yaw) (> 0). Paper: diag(15, 15, 15).
    boundary_layer : float or 3 floats
        Width of the boundary layer replacing sign(s) by sat(s / phi) (>= 0); 0 keeps the
        paper's sign().
    """

    name: ClassVar[str] = "smc"
    alpha: tuple[float, ...]
    rho: tuple[float, ...]
    gamma: tuple[float, ...]
    boundary_layer: tuple[float, ...]

    def __init__(
        self,
        *,
        alpha: float | Sequence[float] = 0.05,
        rho: float | Sequence[float] = (1.5, 3.0, 12.0),
        gamma: float | Sequence[float] = (15.0, 15.0, 15.0),
        boundary_layer: float | Sequence[float] = 0.0,
    ) -> None:
        object.__setattr__(self, "alpha", diag3("controller.alpha", alpha))
        object.__setattr__(self, "rho", diag3("controller.rho", rho))
        object.__setattr__(self, "gamma", diag3("controller.gamma", gamma))
        object.__setattr__(
            self,
            "boundary_layer",
            diag3("controller.boundary_layer", boundary_layer, positive=False),
        )

    def pack(self) -> ControllerPack:
        gains = np.zeros(GAINS_SIZE)
        gains[0:3] = self.alpha
        gains[3:6] = self.rho
        gains[6:9] = self.gamma
        gains[11:14] = self.boundary_layer
        gains[16] = MAP_MODEL
        return ControllerPack(KIND_SMC, gains, *ControllerPack.empty_fls())

    def gains_dict(self) -> dict[str, object]:
        return {
            "alpha": list(self.alpha),
            "rho": list(self.rho),
            "gamma": list(self.gamma),
            "boundary_layer": list(self.boundary_layer),
        }


@njit(cache=True, inline="always")
def smc_axis(
    e: float, e_dot: float, alpha: float, rho: float, gamma: float, phi: float
) -> tuple[float, float]:
    """One axis of the SMC: surface (11) and acceleration command from (12)-(13).

    Parameters
    ----------
    e, e_dot : float
        Error and its rate (m, m/s; rad, rad/s on yaw).
    alpha, rho, gamma, phi : float
        Gains of this axis (see :class:`SMC`).

    Returns
    -------
    tuple of float
        ``(a, s)``: the acceleration command and the sliding variable.
    """
    s = e_dot + alpha * e
    a = -alpha * e_dot - rho * s - gamma * switch(s, phi)
    return a, s
