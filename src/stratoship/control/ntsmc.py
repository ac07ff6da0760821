"""Nonsingular terminal sliding mode control, (18)-(28)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Final

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.control.base import (
    ControlLaw,
    LawContext,
    LawPack,
    Observation,
    Oracle,
    OracleOutput,
    Tunable,
    diag3,
    switch,
)
from stratoship.engine.layout import ED, N_CORE, SV, A, E
from stratoship.numerics import INT_POWER_MAX, cbrt_normal, int_power

__all__ = [
    "NTSMC",
    "Q_MAX",
    "command_lanes",
    "finite_time",
    "init_lane",
    "ntsm_lanes",
    "ntsmc_axis",
    "ntsmc_axis_root",
    "park_lane",
    "terminal_predictions",
    "update_lanes",
    "validate_pq",
]

FloatArray = npt.NDArray[np.float64]
Arrays = tuple[FloatArray, ...]

#: The largest q the engine takes (its integer powers go up to 2 q - 1 <= INT_POWER_MAX).
Q_MAX: Final = (INT_POWER_MAX + 1) // 2

_TINY: Final = 2.2250738585072014e-308  # the smallest normal float
_HUGE: Final = 1.7976931348623157e308  # the largest finite float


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
class NTSMC(ControlLaw):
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
    title: ClassVar[str] = "NTSMC"
    tunable: ClassVar[Mapping[str, Tunable]] = {
        "lam": Tunable(1e-2, 1e2),
        "kappa": Tunable(1e-2, 1e2),
    }
    mapping: ClassVar[str] = "model"
    blocks: ClassVar[tuple[tuple[str, int], ...]] = (("root", 3),)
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

    def ntsm_gains(self) -> FloatArray:
        """``[lambda (3), kappa (3), phi (3), p, q]``, what :func:`ntsm_lanes` reads."""
        return np.array([*self.lam, *self.kappa, *self.boundary_layer, self.p, self.q])

    def pack(self, ctx: LawContext) -> LawPack:
        return LawPack(vectors=(self.ntsm_gains(),))

    def to_dict(self) -> dict[str, Any]:
        return {
            "lam": list(self.lam),
            "kappa": list(self.kappa),
            "p": self.p,
            "q": self.q,
            "boundary_layer": list(self.boundary_layer),
        }

    def oracle(self, ctx: LawContext) -> Oracle:
        return NTSMOracle(self)

    def predictions(
        self, e_reach: Sequence[FloatArray], tol: Sequence[float]
    ) -> tuple[list[FloatArray], list[FloatArray]]:
        return terminal_predictions(self.lam, self.p, self.q, e_reach, tol)


class NTSMOracle(Oracle):
    """(18) and (23) in vector form (the model terms come from the force mapping)."""

    def __init__(self, law: NTSMC) -> None:
        self.lam = np.array(law.lam)
        self.kappa = np.array(law.kappa)
        self.phi = np.array(law.boundary_layer)
        self.p, self.q = law.p, law.q

    def command(self, obs: Observation) -> OracleOutput:
        from stratoship.reference import sig as sig_np
        from stratoship.reference import switch as switch_np

        ratio = self.p / self.q
        s = obs.e + sig_np(obs.e_dot, ratio) / self.lam
        a = -(self.q / self.p) * self.lam * sig_np(obs.e_dot, 2.0 - ratio) - self.kappa * (
            switch_np(s, self.phi)
        )
        return OracleOutput(a=a, s=s, f_hat=np.zeros(3))


def terminal_predictions(
    lam: Sequence[float], p: int, q: int, e_reach: Sequence[FloatArray], tol: Sequence[float]
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Formula (28) and the time to ``|e_i| = tol_i`` on the terminal surface.

    On ``s = 0``, ``e_dot = -sig(lambda e)^(q/p)``; integrating gives (28),
    ``p / (p - q) lambda^(-q/p) |e_r|^(1 - q/p)`` to exactly zero, and
    ``p / (p - q) lambda^(-q/p) (|e_r|^(1 - q/p) - tol^(1 - q/p))`` to the tolerance
    (0 where ``|e_r| <= tol``), s.
    """
    pred28, pred_tol = [], []
    k = 1.0 - q / p
    for i in range(3):
        e_r = np.abs(np.asarray(e_reach[i], dtype=np.float64))
        c = p / (p - q) * lam[i] ** (-q / p)
        # the C library's pow per value, not numpy's array power: numpy dispatches that by
        # the CPU (its AVX-512 build has its own power, with other last bits), and these
        # predictions go into runs.csv and metrics.json, which must be the same everywhere
        e_k = np.array([math.pow(v, k) for v in e_r.ravel()], dtype=np.float64)
        e_k = e_k.reshape(e_r.shape)
        pred28.append(c * e_k)
        with np.errstate(invalid="ignore"):
            pred_tol.append(np.where(e_r > tol[i], c * (e_k - math.pow(tol[i], k)), 0.0))
    return pred28, pred_tol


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


@njit(cache=True, inline="always", error_model="numpy")
def ntsm_lanes(W: FloatArray, L: int, root: int, g: FloatArray) -> None:
    """(18) and (23) for every lane: ``s`` and ``a`` from ``e``, ``e_dot``.

    ``g`` is :meth:`NTSMC.ntsm_gains`; ``root`` the offset of three scratch variables for
    ``y = |e_dot|^(1/q)``: a vectorised cube root for the paper's q = 3 (zero and the
    subnormals fixed after a vectorised count), libm's ``pow`` otherwise.
    """
    p_int = int(g[9])
    q_int = int(g[10])
    inv_q = 1.0 / q_int if q_int > 0 else 0.0
    if q_int == 3:
        for i in range(3):
            for n in range(L):
                W[(root + i) * L + n] = cbrt_normal(abs(W[(ED + i) * L + n]))
        n_odd = 0
        for j in range(3 * L):  # a count first (vectorised), then the rare fix-ups
            y = abs(W[ED * L + j])  # (the three axes' e_dot are 3 L consecutive floats)
            n_odd += not (_TINY <= y <= _HUGE)  # 0 and the subnormals
        if n_odd > 0:
            for i in range(3):
                for n in range(L):
                    y = abs(W[(ED + i) * L + n])
                    if not (_TINY <= y <= _HUGE):
                        W[(root + i) * L + n] = y ** (1.0 / 3.0)
    else:
        for i in range(3):
            for n in range(L):
                W[(root + i) * L + n] = abs(W[(ED + i) * L + n]) ** inv_q
    for i in range(3):
        for n in range(L):
            W[(A + i) * L + n], W[(SV + i) * L + n] = ntsmc_axis_root(
                W[(E + i) * L + n], W[(ED + i) * L + n], W[(root + i) * L + n],
                g[i], g[3 + i], p_int, q_int, g[6 + i],
            )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def command_lanes(
    lanes: tuple[int, ...], W: FloatArray, k: int, t: float, dt: float, V: Arrays,
    T: Arrays, S: Arrays,
) -> None:  # fmt: skip
    """:func:`ntsm_lanes` with the law's one block (the root) at ``N_CORE``."""
    ntsm_lanes(W, len(lanes), N_CORE, V[0])


@njit(cache=True, inline="always")
def init_lane(
    lanes: tuple[int, ...], W: FloatArray, n: int, V: Arrays, T: Arrays, S: Arrays,
    x0: FloatArray, eta_d: FloatArray,
) -> None:  # fmt: skip
    """No state."""


@njit(cache=True, inline="always")
def update_lanes(
    lanes: tuple[int, ...],
    W: FloatArray,
    k: int,
    dt: float,
    V: Arrays,
    T: Arrays,
    S: Arrays,
) -> None:
    """No state."""


@njit(cache=True, inline="always")
def park_lane(
    lanes: tuple[int, ...], W: FloatArray, n: int, V: Arrays, T: Arrays, S: Arrays
) -> None:
    """No state."""
