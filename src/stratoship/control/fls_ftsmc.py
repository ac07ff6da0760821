"""FLS-FTSMC, (30) with the adaptive law (33): NTSMC with a learned f instead of a model."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.control.base import (
    KIND_FLS_FTSMC,
    MAP_IDENTITY,
    MAP_INERTIA,
    Controller,
    ControllerPack,
)
from stratoship.control.fuzzy import FuzzyApproximator, _check_inputs
from stratoship.control.ntsmc import NTSMC

__all__ = ["FLSFTSMC", "N_MERGED_INPUTS", "merged_logit_table"]

#: Inputs of the merged affine logits: x, y, e_psi, psi, eta_dot (3), eta_ddot (3).
N_MERGED_INPUTS = 10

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


@njit(cache=True)
def merged_logit_table(
    centres: npt.NDArray[np.float64],
    in_scale: npt.NDArray[np.float64],
    eta_d: npt.NDArray[np.float64],
    out: npt.NDArray[np.float64],
) -> None:
    """The affine fuzzy logits of the paper's 15 inputs, as 10 inputs, into ``out``.

    The paper's input ``x = [e, e_dot, eta, eta_dot, eta_ddot]`` repeats itself: with a fixed
    target ``e_dot = eta_dot``, and ``e = eta - eta_d`` on x and y (not on the yaw, whose
    error is wrapped). The logit ``g_l = c0_l + sum_j x_j s_j C_lj`` of the affine form
    (:func:`stratoship.control.fuzzy.fls_basis`) is therefore, exactly in exact arithmetic,
    ``g_l = k_l + sum_j w_j B_lj`` over the 10 inputs
    ``w = [x, y, e_psi, psi, eta_dot (3), eta_ddot (3)]`` (m, m, rad, rad, m/s, m/s,
    rad/s, m/s^2, m/s^2, rad/s^2), with the scales folded into ``B`` and the target into
    ``k``. One run's table, since ``k`` holds its target.

    Parameters
    ----------
    centres : numpy.ndarray, shape (n_rules, 16)
        The affine form of :func:`stratoship.control.fuzzy.kernel_tables`.
    in_scale : numpy.ndarray, shape (15,)
        Its (width-folded) reciprocal input scales.
    eta_d : numpy.ndarray, shape (3,)
        The run's target (m, m, rad).
    out : numpy.ndarray, shape (n_rules, 11)
        Output: ``B`` in columns 0-9 and ``k`` in column 10.
    """
    for ell in range(centres.shape[0]):
        c = centres[ell]
        out[ell, 0] = in_scale[0] * c[0] + in_scale[6] * c[6]  # e_x and x
        out[ell, 1] = in_scale[1] * c[1] + in_scale[7] * c[7]  # e_y and y
        out[ell, 2] = in_scale[2] * c[2]  # e_psi
        out[ell, 3] = in_scale[8] * c[8]  # psi
        for i in range(3):
            out[ell, 4 + i] = in_scale[3 + i] * c[3 + i] + in_scale[9 + i] * c[9 + i]
            out[ell, 7 + i] = in_scale[12 + i] * c[12 + i]
        out[ell, 10] = c[15] - in_scale[0] * c[0] * eta_d[0] - in_scale[1] * c[1] * eta_d[1]
