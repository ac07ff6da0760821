"""Planar kinematics: the rotation J(psi) of (1), J_dot nu and the angle wrap.

Scalar kernels compiled with numba; they also run as plain Python through ``.py_func``.
"""

from __future__ import annotations

import math
from typing import Final

from numba import njit

__all__ = [
    "ROTATE_TAYLOR_MAX",
    "body_to_earth",
    "earth_to_body",
    "j_dot_nu",
    "rotate_small",
    "rotate_taylor",
    "wrap_angle",
]


@njit(cache=True, inline="always")
def wrap_angle(angle: float) -> float:
    """Smallest signed angle: wrap ``angle`` (rad) to the interval (-pi, pi]."""
    two_pi = 2.0 * math.pi
    # within one turn either side, the floor below is 0 or +-1: the same result without it
    if -math.pi < angle <= math.pi:
        return angle
    if math.pi < angle <= 3.0 * math.pi:
        wrapped = angle - two_pi
    elif -3.0 * math.pi < angle <= -math.pi:
        wrapped = angle + two_pi
    else:
        wrapped = angle - two_pi * math.floor((angle + math.pi) / two_pi)
    if wrapped <= -math.pi:
        wrapped += two_pi
    elif wrapped > math.pi:
        wrapped -= two_pi
    return wrapped


@njit(cache=True, inline="always")
def body_to_earth(c: float, s: float, u: float, v: float) -> tuple[float, float]:
    """Rotate a body-frame planar vector to the earth frame, eq. (1)/(4): ``J(psi) [u, v]``.

    Parameters
    ----------
    c, s : float
        ``cos psi`` and ``sin psi`` of the heading psi.
    u, v : float
        Body-frame components (any unit).

    Returns
    -------
    tuple of float
        Earth-frame components ``(x, y)`` in the same unit.
    """
    return c * u - s * v, s * u + c * v


@njit(cache=True, inline="always")
def earth_to_body(c: float, s: float, x: float, y: float) -> tuple[float, float]:
    """Rotate an earth-frame planar vector to the body frame: ``J(psi)^T [x, y]``.

    ``c, s`` are ``cos psi, sin psi``.
    """
    return c * x + s * y, -s * x + c * y


@njit(cache=True, inline="always")
def j_dot_nu(c: float, s: float, u: float, v: float, r: float) -> tuple[float, float]:
    """The planar part of ``J_dot(psi) nu = r [-u sin psi - v cos psi, u cos psi - v sin psi]``.

    Parameters
    ----------
    c, s : float
        ``cos psi``, ``sin psi``.
    u, v, r : float
        Body velocity (m/s, m/s, rad/s).

    Returns
    -------
    tuple of float
        Earth-frame acceleration components, m/s^2 (the yaw component is 0).
    """
    return r * (-u * s - v * c), r * (u * c - v * s)


#: The largest ``|delta|`` for which :func:`rotate_taylor` is exact to double precision, rad.
ROTATE_TAYLOR_MAX: Final = 0.01


@njit(cache=True, inline="always")
def rotate_small(c: float, s: float, delta: float) -> tuple[float, float]:
    """``(cos(psi + delta), sin(psi + delta))`` from ``c = cos psi``, ``s = sin psi``.

    The RK4 stages turn the heading by ``delta = h r`` (tiny); for ``|delta| < 0.01`` the
    Taylor series of cos/sin to the 8th/9th power is exact to double precision (truncation
    below 1e-22), so the stages need no new trigonometric call (:func:`rotate_taylor`).
    Larger angles use math.
    """
    if abs(delta) < ROTATE_TAYLOR_MAX:
        return rotate_taylor(c, s, delta)
    cd = math.cos(delta)
    sd = math.sin(delta)
    return c * cd - s * sd, s * cd + c * sd


@njit(cache=True, inline="always")
def rotate_taylor(c: float, s: float, delta: float) -> tuple[float, float]:
    """:func:`rotate_small` by the Taylor series alone: exact for ``|delta| < 0.01``; no call.

    The engine computes this for every run of a group at once and redoes the rare larger
    angles with :func:`rotate_small`.
    """
    d2 = delta * delta
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40320.0))))
    sd = delta * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0 - d2 / 362880.0))))
    return c * cd - s * sd, s * cd + c * sd
