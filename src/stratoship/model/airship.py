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

from stratoship.model.aero import aero_default, aero_forces

__all__ = ["coriolis", "mass_matrix", "mass_matrix_inverse", "n_vector", "n_vector_default"]

FloatArray = npt.NDArray[np.float64]


@njit(cache=True)
def mass_matrix(p: FloatArray) -> FloatArray:
    """The mass matrix (3), ``M = M_RB + M_A``.

    Parameters
    ----------
    p : numpy.ndarray, shape (9,)
        Packed airship parameters.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``M`` in kg, kg m, kg m^2.
    """
    m, m_u, m_v, I_z, I_r, x_G, y_G = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    M = np.zeros((3, 3))
    M[0, 0] = m + m_u
    M[0, 2] = M[2, 0] = -m * y_G
    M[1, 1] = m + m_v
    M[1, 2] = M[2, 1] = m * x_G
    M[2, 2] = I_z + I_r
    return M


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
    m: float,
    m_u: float,
    m_v: float,
    x_G: float,
    y_G: float,
    u: float,
    v: float,
    r: float,
    u_r: float,
    v_r: float,
) -> tuple[float, float, float]:
    """Rigid-body and added-mass Coriolis-centripetal terms ``C_RB(nu) nu + C_A(nu_r) nu_r``.

    Parameters
    ----------
    m, m_u, m_v : float
        Mass and added masses, kg.
    x_G, y_G : float
        Centre of gravity in body axes, m.
    u, v, r : float
        Body velocity (m/s, m/s, rad/s).
    u_r, v_r : float
        Air-relative body velocity, m/s.

    Returns
    -------
    tuple of float
        Force (N, N) and yaw moment (N m).
    """
    c_u = -m * v * r - m * x_G * r * r - m_v * v_r * r
    c_v = m * u * r - m * y_G * r * r + m_u * u_r * r
    c_r = m * x_G * u * r + m * y_G * v * r + (m_v - m_u) * u_r * v_r
    return c_u, c_v, c_r


@njit(cache=True, inline="always")
def n_vector(
    m: float,
    m_u: float,
    m_v: float,
    x_G: float,
    y_G: float,
    K: float,
    K23: float,
    rho: float,
    aero_kind: int,
    aero_c: FloatArray | tuple[float, ...],
    aero_table: FloatArray,
    u: float,
    v: float,
    r: float,
    u_w: float,
    v_w: float,
) -> tuple[float, float, float]:
    """The nonlinear term ``N(nu) = C_RB(nu) nu + C_A(nu_r) nu_r - F_a(nu_r)`` of (2), (5)-(8).

    The airship's parameters come as scalars (the engine keeps one airship per lane).

    Parameters
    ----------
    m, m_u, m_v : float
        Mass and added masses, kg.
    x_G, y_G : float
        Centre of gravity in body axes, m.
    K : float
        Hull volume, m^3.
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
    c_u, c_v, c_r = coriolis(m, m_u, m_v, x_G, y_G, u, v, r, u_r, v_r)
    X, Y, Nm = aero_forces(u_r, v_r, rho, K, K23, aero_kind, aero_c, aero_table)
    return c_u - X, c_v - Y, c_r - Nm


@njit(cache=True, inline="always")
def n_vector_default(
    m: float,
    m_u: float,
    m_v: float,
    x_G: float,
    y_G: float,
    K: float,
    K23: float,
    rho: float,
    aero_c: FloatArray | tuple[float, ...],
    u: float,
    v: float,
    r: float,
    u_w: float,
    v_w: float,
) -> tuple[float, float, float]:
    """:func:`n_vector` with the default aerodynamics, every call inlined (no branch left).

    The same arithmetic as :func:`n_vector` with ``aero_kind = 1``; a loop of these over many
    airships vectorises, which a loop with a call in it does not.
    """
    u_r = u - u_w
    v_r = v - v_w
    c_u, c_v, c_r = coriolis(m, m_u, m_v, x_G, y_G, u, v, r, u_r, v_r)
    X, Y, Nm = aero_default(u_r, v_r, rho, K, K23, aero_c)
    return c_u - X, c_v - Y, c_r - Nm
