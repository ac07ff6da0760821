"""Airship dynamics (2)-(8): the mass matrix, C_RB + C_A on the air-relative velocity, F_a.

The model, in the standard (Fossen) sign convention the paper's structure follows::

    eta_dot = J(psi) nu                                              (1)
    M nu_dot + N(nu) = tau + tau_d,   G = 0 (neutral buoyancy)       (2)
    N(nu) = C_RB(nu) nu + C_A(nu_r) nu_r - F_a(nu_r)                 (5)-(8)

with ``nu_r = [u - u_w, v - v_w, r]`` the air-relative velocity (wind ``u_w, v_w`` in body
axes; zero in the paper). The Munk moment ``(m_v - m_u) u_r v_r`` sits in the added-mass
term (spec decision), so ``nu^T (C_RB + C_A)(nu) nu = 0``.

Parameters are packed in the order of :data:`stratoship.params.PARAM_NAMES`:
``p = [m, m_u, m_v, I_z, I_r, x_G, y_G, z_G, K]``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.model.aero import aero_forces

__all__ = ["coriolis", "mass_matrix_inverse", "n_vector", "nu_dot"]

FloatArray = npt.NDArray[np.float64]


@njit(cache=True)
def mass_matrix_inverse(p: FloatArray) -> FloatArray:
    """Inverse of the mass matrix (3).

    Parameters
    ----------
    p : numpy.ndarray, shape (9,)
        Packed airship parameters.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``M^-1`` in 1/kg, 1/(kg m), 1/(kg m^2).
    """
    m, m_u, m_v, I_z, I_r, x_G, y_G = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    A = m + m_u
    B = -m * y_G
    D = m + m_v
    E = m * x_G
    F = I_z + I_r
    # M = [[A, 0, B], [0, D, E], [B, E, F]]; symmetric, inverted by cofactors.
    det = A * (D * F - E * E) - B * B * D
    Minv = np.empty((3, 3))
    Minv[0, 0] = (D * F - E * E) / det
    Minv[0, 1] = B * E / det
    Minv[0, 2] = -B * D / det
    Minv[1, 1] = (A * F - B * B) / det
    Minv[1, 2] = -A * E / det
    Minv[2, 2] = A * D / det
    Minv[1, 0] = Minv[0, 1]
    Minv[2, 0] = Minv[0, 2]
    Minv[2, 1] = Minv[1, 2]
    return Minv


@njit(cache=True, inline="always")
def coriolis(
    p: FloatArray, u: float, v: float, r: float, u_r: float, v_r: float
) -> tuple[float, float, float]:
    """Rigid-body and added-mass Coriolis-centripetal terms ``C_RB(nu) nu + C_A(nu_r) nu_r``.

    Parameters
    ----------
    p : numpy.ndarray, shape (9,)
        Packed airship parameters.
    u, v, r : float
        Body velocity (m/s, m/s, rad/s).
    u_r, v_r : float
        Air-relative body velocity, m/s.

    Returns
    -------
    tuple of float
        Force (N, N) and yaw moment (N m).
    """
    m, m_u, m_v, x_G, y_G = p[0], p[1], p[2], p[5], p[6]
    c_u = -m * v * r - m * x_G * r * r - m_v * v_r * r
    c_v = m * u * r - m * y_G * r * r + m_u * u_r * r
    c_r = m * x_G * u * r + m * y_G * v * r + (m_v - m_u) * u_r * v_r
    return c_u, c_v, c_r


@njit(cache=True, inline="always")
def n_vector(
    p: FloatArray,
    K23: float,
    rho: float,
    aero_kind: int,
    aero_c: FloatArray,
    aero_table: FloatArray,
    u: float,
    v: float,
    r: float,
    u_w: float,
    v_w: float,
) -> tuple[float, float, float]:
    """The nonlinear term ``N(nu) = C_RB(nu) nu + C_A(nu_r) nu_r - F_a(nu_r)`` of (2), (5)-(8).

    Parameters
    ----------
    p : numpy.ndarray, shape (9,)
        Packed airship parameters.
    K23 : float
        ``K^(2/3)``, m^2.
    rho : float
        Air density, kg/m^3.
    aero_kind, aero_c, aero_table
        Packed aerodynamic model (:class:`stratoship.model.aero.AeroPack`).
    u, v, r : float
        Body velocity (m/s, m/s, rad/s).
    u_w, v_w : float
        Wind in body axes, m/s.

    Returns
    -------
    tuple of float
        ``N_u`` (N), ``N_v`` (N), ``N_r`` (N m).
    """
    u_r = u - u_w
    v_r = v - v_w
    c_u, c_v, c_r = coriolis(p, u, v, r, u_r, v_r)
    X, Y, Nm = aero_forces(u_r, v_r, rho, p[8], K23, aero_kind, aero_c, aero_table)
    return c_u - X, c_v - Y, c_r - Nm


@njit(cache=True, inline="always")
def nu_dot(
    p: FloatArray,
    Minv: FloatArray,
    K23: float,
    rho: float,
    aero_kind: int,
    aero_c: FloatArray,
    aero_table: FloatArray,
    u: float,
    v: float,
    r: float,
    u_w: float,
    v_w: float,
    f_u: float,
    f_v: float,
    f_r: float,
) -> tuple[float, float, float]:
    """Body acceleration from (2): ``nu_dot = M^-1 (tau + tau_d - N(nu))``.

    Parameters
    ----------
    p : numpy.ndarray, shape (9,)
        Packed airship parameters.
    Minv : numpy.ndarray, shape (3, 3)
        Inverse of the mass matrix of ``p``.
    K23 : float
        ``K^(2/3)``, m^2.
    rho, aero_kind, aero_c, aero_table
        Air density (kg/m^3) and the packed aerodynamic model.
    u, v, r : float
        Body velocity (m/s, m/s, rad/s).
    u_w, v_w : float
        Wind in body axes, m/s.
    f_u, f_v, f_r : float
        Total applied force and moment ``tau + tau_d`` (N, N, N m).

    Returns
    -------
    tuple of float
        ``u_dot, v_dot`` (m/s^2) and ``r_dot`` (rad/s^2).
    """
    N_u, N_v, N_r = n_vector(p, K23, rho, aero_kind, aero_c, aero_table, u, v, r, u_w, v_w)
    b_u = f_u - N_u
    b_v = f_v - N_v
    b_r = f_r - N_r
    return (
        Minv[0, 0] * b_u + Minv[0, 1] * b_v + Minv[0, 2] * b_r,
        Minv[1, 0] * b_u + Minv[1, 1] * b_v + Minv[1, 2] * b_r,
        Minv[2, 0] * b_u + Minv[2, 1] * b_v + Minv[2, 2] * b_r,
    )
