"""Aerodynamic coefficient models: the F_a(nu_r) term of (6)-(8).

The paper gives the structure ``X_a = Q K^(2/3) C_X``, ``Y_a = Q K^(2/3) C_Y``,
``N_a = Q K C_n`` (Q = 0.5 rho V^2, K the hull volume) but no coefficient values. With no
pitch in the planar model (alpha = 0) the coefficients are functions of the sideslip
``beta = atan2(v_r, u_r)`` only. A model is a small frozen object; the compiled engine
receives it packed as ``(kind, coefficients, table)``:

* :class:`NoAero` - no aerodynamic force (kind 0); the energy-conservation checks use it.
* :class:`DefaultAero` - the project's default (kind 1), written algebraically
  (``cos beta = u_r / V``, ``sin beta = v_r / V``, so no trigonometry and no square root)::

      C_X = -C_D0 cos^2 beta
      C_Y = C_Y_fin sin 2 beta + C_Y_cross sin beta |sin beta|
      C_n = C_n_fin sin 2 beta

* :class:`TabulatedAero` - any user model (kind 2): the three coefficients tabulated on a
  uniform grid of beta over [-pi, pi] and interpolated linearly;
  :meth:`TabulatedAero.from_functions` samples user-written functions.

The values of the default and their sources are in ``docs/model.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar, Final

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = [
    "AERO_KIND",
    "AeroModel",
    "AeroPack",
    "DefaultAero",
    "NoAero",
    "TabulatedAero",
    "aero_default",
    "aero_forces",
    "aero_model",
]

AERO_NONE: Final = 0
AERO_DEFAULT: Final = 1
AERO_TABLE: Final = 2
AERO_KIND: Final[dict[str, int]] = {"none": AERO_NONE, "default": AERO_DEFAULT, "table": AERO_TABLE}

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AeroPack:
    """An aerodynamic model packed for the compiled engine.

    Attributes
    ----------
    kind : int
        0 none, 1 default algebraic form, 2 table.
    coefficients : numpy.ndarray, shape (4,)
        ``[-C_D0, C_Y_fin, C_Y_cross, C_n_fin]`` for kind 1, zeros otherwise.
    table : numpy.ndarray, shape (3, n_beta)
        Rows C_X, C_Y, C_n on a uniform beta grid over [-pi, pi] for kind 2;
        shape (3, 2) zeros otherwise.
    """

    kind: int
    coefficients: FloatArray
    table: FloatArray


class AeroModel:
    """Base of the aerodynamic coefficient models (C_X, C_Y, C_n as functions of beta)."""

    name: ClassVar[str] = ""

    def coefficients(self, beta: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(C_X, C_Y, C_n)`` at sideslip angles ``beta`` (rad), each of beta's shape."""
        raise NotImplementedError

    def pack(self) -> AeroPack:
        """Pack the model for the compiled engine."""
        raise NotImplementedError


@dataclass(frozen=True, slots=True)
class NoAero(AeroModel):
    """No aerodynamic forces: ``F_a = 0``."""

    name: ClassVar[str] = "none"

    def coefficients(self, beta: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        b = np.asarray(beta, dtype=np.float64)
        zero = np.zeros_like(b)
        return zero, zero.copy(), zero.copy()

    def pack(self) -> AeroPack:
        return AeroPack(AERO_NONE, np.zeros(4), np.zeros((3, 2)))


@dataclass(frozen=True, slots=True)
class DefaultAero(AeroModel):
    """The project's default body-axis coefficients (spec decision; docs/model.md).

    Parameters
    ----------
    C_D0 : float
        Zero-sideslip drag coefficient on the volumetric area ``K^(2/3)`` (>= 0).
        Default 0.035: Hoerner hull drag ~0.025 at 10 m/s, x1.4 for fins and gondola.
    C_Y_fin : float
        Fin side-force slope term, coefficient of ``sin 2 beta``. Default -0.12.
    C_Y_cross : float
        Viscous crossflow term, coefficient of ``sin beta |sin beta|``. Default -0.8.
    C_n_fin : float
        Fin restoring yaw moment, coefficient of ``sin 2 beta`` on ``K``. Default +0.13.
    """

    name: ClassVar[str] = "default"
    C_D0: float = 0.035
    C_Y_fin: float = -0.12
    C_Y_cross: float = -0.8
    C_n_fin: float = 0.13

    def __post_init__(self) -> None:
        for fname in ("C_D0", "C_Y_fin", "C_Y_cross", "C_n_fin"):
            value = getattr(self, fname)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"aerodynamics.{fname} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"aerodynamics.{fname} must be finite, got {value!r}")
            object.__setattr__(self, fname, float(value))
        if self.C_D0 < 0.0:
            raise ValueError(f"aerodynamics.C_D0 must be >= 0, got {self.C_D0!r}")

    def coefficients(self, beta: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        b = np.asarray(beta, dtype=np.float64)
        sb, cb = np.sin(b), np.cos(b)
        c_x = -self.C_D0 * cb**2
        c_y = self.C_Y_fin * 2.0 * sb * cb + self.C_Y_cross * sb * np.abs(sb)
        c_n = self.C_n_fin * 2.0 * sb * cb
        return c_x, c_y, c_n

    def pack(self) -> AeroPack:
        coeffs = np.array([-self.C_D0, self.C_Y_fin, self.C_Y_cross, self.C_n_fin])
        return AeroPack(AERO_DEFAULT, coeffs, np.zeros((3, 2)))


@dataclass(frozen=True, slots=True)
class TabulatedAero(AeroModel):
    """Coefficients tabulated on a uniform sideslip grid over [-pi, pi], linear in between.

    Parameters
    ----------
    C_X, C_Y, C_n : tuple of float
        Coefficient values at ``beta_k = -pi + 2 pi k / (n - 1)``, k = 0..n-1, n >= 3.
        The first and last values (beta = -pi and +pi) must agree.
    """

    name: ClassVar[str] = "table"
    C_X: tuple[float, ...] = field(default=())
    C_Y: tuple[float, ...] = field(default=())
    C_n: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(self.C_X)
        for fname in ("C_X", "C_Y", "C_n"):
            values = np.asarray(getattr(self, fname), dtype=np.float64)
            if values.ndim != 1 or values.size != n or n < 3:
                raise ValueError(
                    f"aerodynamics.{fname} must hold the same number (>= 3) of values as C_X, "
                    f"got {values.size}"
                )
            if not np.all(np.isfinite(values)):
                raise ValueError(f"aerodynamics.{fname} must be finite, got {values.tolist()}")
            if not math.isclose(values[0], values[-1], rel_tol=1e-9, abs_tol=1e-12):
                raise ValueError(
                    f"aerodynamics.{fname} must be periodic (value at -pi equals value at +pi), "
                    f"got {values[0]!r} and {values[-1]!r}"
                )
            object.__setattr__(self, fname, tuple(float(v) for v in values))

    @classmethod
    def from_functions(
        cls,
        c_x: Callable[[FloatArray], FloatArray],
        c_y: Callable[[FloatArray], FloatArray],
        c_n: Callable[[FloatArray], FloatArray],
        *,
        n_beta: int = 721,
    ) -> TabulatedAero:
        """Sample user functions of beta (rad, vectorised) on ``n_beta`` grid points."""
        beta = np.linspace(-np.pi, np.pi, n_beta)
        return cls(
            C_X=tuple(np.asarray(c_x(beta), dtype=np.float64)),
            C_Y=tuple(np.asarray(c_y(beta), dtype=np.float64)),
            C_n=tuple(np.asarray(c_n(beta), dtype=np.float64)),
        )

    def coefficients(self, beta: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        b = np.asarray(beta, dtype=np.float64)
        grid = np.linspace(-np.pi, np.pi, len(self.C_X))
        return (
            np.interp(b, grid, self.C_X),
            np.interp(b, grid, self.C_Y),
            np.interp(b, grid, self.C_n),
        )

    def pack(self) -> AeroPack:
        return AeroPack(AERO_TABLE, np.zeros(4), np.array([self.C_X, self.C_Y, self.C_n]))


def aero_model(name: str) -> AeroModel:
    """Return the named built-in model with its default values (``"default"`` or ``"none"``)."""
    models: dict[str, type[AeroModel]] = {"default": DefaultAero, "none": NoAero}
    try:
        return models[name]()
    except KeyError:
        raise ValueError(
            f"aerodynamics.model must be one of {sorted(models)} (or a table), got {name!r}"
        ) from None


@njit(cache=True)
def aero_forces(
    u_r: float,
    v_r: float,
    rho: float,
    K: float,
    K23: float,
    kind: int,
    coefficients: FloatArray | tuple[float, ...],
    table: FloatArray,
) -> tuple[float, float, float]:
    """Aerodynamic force and moment ``F_a = [X_a, Y_a, N_a]`` of (6)-(8), body axes.

    Parameters
    ----------
    u_r, v_r : float
        Air-relative body velocity, m/s.
    rho : float
        Air density, kg/m^3.
    K : float
        Hull volume, m^3.
    K23 : float
        ``K^(2/3)``, m^2 (computed once per run by the caller).
    kind : int
        0 none, 1 default algebraic form, 2 table (see :class:`AeroPack`).
    coefficients : numpy.ndarray, shape (4,)
    table : numpy.ndarray, shape (3, n_beta)

    Returns
    -------
    tuple of float
        ``X_a`` (N), ``Y_a`` (N), ``N_a`` (N m).
    """
    if kind == AERO_NONE:
        return 0.0, 0.0, 0.0
    half_rho = 0.5 * rho
    if kind == AERO_DEFAULT:
        return aero_default(u_r, v_r, rho, K, K23, coefficients)
    V2 = u_r * u_r + v_r * v_r
    if V2 == 0.0:
        return 0.0, 0.0, 0.0
    beta = math.atan2(v_r, u_r)
    n = table.shape[1]
    pos = (beta + math.pi) / (2.0 * math.pi) * (n - 1)
    k = min(max(math.floor(pos), 0), n - 2)
    w = pos - k
    c_x = (1.0 - w) * table[0, k] + w * table[0, k + 1]
    c_y = (1.0 - w) * table[1, k] + w * table[1, k + 1]
    c_n = (1.0 - w) * table[2, k] + w * table[2, k + 1]
    Q = half_rho * V2
    return Q * K23 * c_x, Q * K23 * c_y, Q * K * c_n


@njit(cache=True, inline="always")
def aero_default(
    u_r: float,
    v_r: float,
    rho: float,
    K: float,
    K23: float,
    coefficients: FloatArray | tuple[float, ...],
) -> tuple[float, float, float]:
    """:func:`aero_forces` of the default algebraic model (kind 1), inlined where it is used.

    Parameters
    ----------
    u_r, v_r : float
        Air-relative body velocity, m/s.
    rho : float
        Air density, kg/m^3.
    K, K23 : float
        Hull volume (m^3) and ``K^(2/3)`` (m^2).
    coefficients : numpy.ndarray of shape (4,), or a tuple of 4 floats
        ``C_X, C_Y1, C_Y2, C_N`` (:class:`DefaultAero`).

    Returns
    -------
    tuple of float
        ``X_a`` (N), ``Y_a`` (N), ``N_a`` (N m).
    """
    half_rho = 0.5 * rho
    # Q cos^2 b = rho u_r^2 / 2, Q sin 2b = rho u_r v_r, Q sin b |sin b| = rho v_r |v_r| / 2.
    X = half_rho * K23 * coefficients[0] * u_r * u_r
    Y = rho * K23 * coefficients[1] * u_r * v_r + half_rho * K23 * coefficients[2] * v_r * abs(v_r)
    N = rho * K * coefficients[3] * u_r * v_r
    return X, Y, N
