"""FLS-FTSMC, (30) with the adaptive law (33): NTSMC with a learned f instead of a model."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from stratoship.control.base import (
    KIND_FLS_FTSMC,
    MAP_IDENTITY,
    MAP_INERTIA,
    Controller,
    ControllerPack,
)
from stratoship.control.fuzzy import FuzzyApproximator, _check_inputs
from stratoship.control.ntsmc import NTSMC

__all__ = ["FLSFTSMC"]

Inertia = Literal["nominal", "identity"]


@dataclass(frozen=True, slots=True, init=False)
class FLSFTSMC(Controller):
    """Fuzzy-approximation nonsingular terminal sliding mode controller, (30) and (33).

    ``a = -f_hat - (q/p) lambda sig(e_dot)^(2 - p/q) - kappa sign(s)`` with
    ``f_hat = Theta^T xi(x)``, ``x = [e, e_dot, eta, eta_dot, eta_ddot]``; the body force is
    ``tau = M_bar J^T (a - J_dot nu)`` - no model of N: f is learned.

    Parameters
    ----------
    lam, kappa, p, q, boundary_layer
        As :class:`stratoship.control.ntsmc.NTSMC`; paper gains by default.
    fls : FuzzyApproximator
        The approximator and its adaptation gains.
    inertia : {"nominal", "identity"}
        ``M_bar``: the controller's nominal inertia (default) or the identity, the
        paper-literal reading (forces of a few newtons: impractical, see docs/model.md).
    """

    name: ClassVar[str] = "fls-ftsmc"
    ntsm: NTSMC
    fls: FuzzyApproximator = field(default_factory=FuzzyApproximator)
    inertia: Inertia = "nominal"

    def __init__(
        self,
        *,
        lam: float | Sequence[float] = (2.0, 4.0, 2.0),
        kappa: float | Sequence[float] = (5.0, 5.0, 5.0),
        p: int = 5,
        q: int = 3,
        boundary_layer: float | Sequence[float] = 0.0,
        fls: FuzzyApproximator | None = None,
        inertia: Inertia = "nominal",
    ) -> None:
        if inertia not in ("nominal", "identity"):
            raise ValueError(f"controller.inertia must be 'nominal' or 'identity', got {inertia!r}")
        approximator = FuzzyApproximator() if fls is None else fls
        _check_inputs(approximator.n_inputs)
        object.__setattr__(
            self, "ntsm", NTSMC(lam=lam, kappa=kappa, p=p, q=q, boundary_layer=boundary_layer)
        )
        object.__setattr__(self, "fls", approximator)
        object.__setattr__(self, "inertia", inertia)

    def pack(self) -> ControllerPack:
        gains = self.ntsm._pack_gains(MAP_INERTIA if self.inertia == "nominal" else MAP_IDENTITY)
        gains[14] = self.fls.gamma_W
        gains[15] = self.fls.beta_W
        return ControllerPack(
            KIND_FLS_FTSMC,
            gains,
            self.fls.centres(),
            self.fls.inv_width(),
            self.fls.in_scale(),
            np.zeros((self.fls.n_rules, 3)),
        )

    def gains_dict(self) -> dict[str, object]:
        out = self.ntsm.gains_dict()
        out["inertia"] = self.inertia
        out["fls"] = self.fls.gains_dict()
        return out
