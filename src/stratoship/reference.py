"""The slow, obviously-correct NumPy reference path of the model and the closed loop.

Everything here is written in matrix form, as the paper and Fossen's textbook write it, with
no numba and no hand-expanded algebra, so that it can be read against the equations and used
by the tests as the reference for the compiled engine (:mod:`stratoship.engine`)::

    eta_dot = J(psi) nu                                                       (1)
    M nu_dot = tau + tau_d - C_RB(nu) nu - C_A(nu_r) nu_r + F_a(nu_r)         (2), (5)-(8)
               + M_A nu_w_dot + rho K [R^T a_w, 0]                            (wind)

:func:`simulate_reference` reproduces the kernel's semantics step for step: the controller
is sampled at ``t_k = k dt`` and reads the exact state, its force is clipped and held over
``[t_k, t_k + dt]`` (zero-order hold), and the plant is integrated by ``substeps`` classic
RK4 steps with the disturbance evaluated at the stage times. Each law brings its own NumPy
oracle (:meth:`stratoship.control.base.ControlLaw.oracle`), written from its equations and
independent of its compiled lane code. It is a plain Python loop over preallocated
arrays, several hundred times slower than :func:`stratoship.engine.run_batch` for one run
(``benchmarks/bench_engine.py`` prints the ratio), and meant for short runs only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from stratoship.actuators.allocation import (
    AllocationPack,
    allocate_rate_aware,
    allocation_pack,
    angle_pack,
)
from stratoship.actuators.dynamics import DynamicsPack, actuator_derivative, dynamics_pack
from stratoship.actuators.layout import ActuatorLayout
from stratoship.actuators.power import DAY_S, J_PER_KWH, propeller_power
from stratoship.control.base import ControlLaw, LawContext, Observation, OracleOutput
from stratoship.disturbances import Disturbance
from stratoship.engine.config import (
    ACTUATOR_METRICS,
    CHANNELS,
    Limits,
    MetricsOnly,
    SavePolicy,
    Tolerances,
    Trajectories,
    actuator_channels,
)
from stratoship.guidance import VANE_MIN_WIND, FixedTarget, Reference, vane_gain
from stratoship.model.aero import AeroModel
from stratoship.params import AirshipParams
from stratoship.wind import Wind
from stratoship.wind.turbulence import normals, outputs, run_keys, stationary, transition

__all__ = [
    "ActuatorPlant",
    "ControlOutput",
    "J",
    "ReferenceResult",
    "WindAt",
    "WindPath",
    "actuator_force",
    "aero_force",
    "coriolis_a",
    "coriolis_rb",
    "eta_ddot",
    "field_sample",
    "force",
    "j_dot_nu",
    "mass_matrix",
    "n_term",
    "observe",
    "plant_rhs",
    "sig",
    "simulate_reference",
    "switch",
    "wrap",
]

FloatArray = npt.NDArray[np.float64]

_COLUMN: Final[dict[str, int]] = {name: i for i, name in enumerate(CHANNELS)}


# --------------------------------------------------------------------------- model


def mass_matrix(p: AirshipParams) -> FloatArray:
    """The inertia matrix M of (3), rigid body plus added mass.

    Parameters
    ----------
    p : AirshipParams
        Airship parameters.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``[[m + m_u, 0, -m y_G], [0, m + m_v, m x_G], [-m y_G, m x_G, I_z + I_r]]``
        (kg, kg m, kg m^2).
    """
    return p.mass_matrix()


def coriolis_rb(p: AirshipParams, nu: npt.ArrayLike) -> FloatArray:
    """Rigid-body Coriolis-centripetal matrix C_RB(nu), Fossen's skew-symmetric 3-DOF form.

    ``C_RB(nu) nu = [-m v r - m x_G r^2, m u r - m y_G r^2, m x_G u r + m y_G v r]``.

    Parameters
    ----------
    p : AirshipParams
        Airship parameters.
    nu : array_like, shape (3,)
        Body velocity ``[u, v, r]`` (m/s, m/s, rad/s).

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Skew-symmetric, so ``nu^T C_RB(nu) nu = 0``. Units kg/s, kg m/s.
    """
    u, v, r = np.asarray(nu, dtype=np.float64)
    m, x_G, y_G = p.m, p.x_G, p.y_G
    c13 = -m * (x_G * r + v)
    c23 = -m * (y_G * r - u)
    return np.array(
        [
            [0.0, 0.0, c13],
            [0.0, 0.0, c23],
            [-c13, -c23, 0.0],
        ]
    )


def coriolis_a(p: AirshipParams, nu_r: npt.ArrayLike) -> FloatArray:
    """Added-mass Coriolis-centripetal matrix C_A(nu_r), Munk moment included (spec decision).

    ``C_A(nu_r) nu_r = [-m_v v_r r, m_u u_r r, (m_v - m_u) u_r v_r]``.

    Parameters
    ----------
    p : AirshipParams
        Airship parameters.
    nu_r : array_like, shape (3,)
        Air-relative body velocity ``[u_r, v_r, r]`` (m/s, m/s, rad/s).

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Skew-symmetric, so ``nu_r^T C_A(nu_r) nu_r = 0``.
    """
    u_r, v_r, _ = np.asarray(nu_r, dtype=np.float64)
    a1 = p.m_u * u_r
    a2 = p.m_v * v_r
    return np.array(
        [
            [0.0, 0.0, -a2],
            [0.0, 0.0, a1],
            [a2, -a1, 0.0],
        ]
    )


def aero_force(p: AirshipParams, aero: AeroModel, rho: float, nu_r: npt.ArrayLike) -> FloatArray:
    """Aerodynamic force and moment F_a(nu_r) of (6)-(8), body axes.

    ``beta = atan2(v_r, u_r)``, ``Q = rho V^2 / 2``, ``X = Q K^(2/3) C_X(beta)``,
    ``Y = Q K^(2/3) C_Y(beta)``, ``N = Q K C_n(beta)``.

    Parameters
    ----------
    p : AirshipParams
        Airship parameters (the hull volume K).
    aero : AeroModel
        Coefficient model, evaluated through ``aero.coefficients(beta)``.
    rho : float
        Air density, kg/m^3.
    nu_r : array_like, shape (3,)
        Air-relative body velocity (m/s, m/s, rad/s).

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``[X_a, Y_a, N_a]`` in N, N, N m.
    """
    u_r, v_r, _ = np.asarray(nu_r, dtype=np.float64)
    V = math.hypot(u_r, v_r)
    beta = math.atan2(v_r, u_r)
    C_X, C_Y, C_n = aero.coefficients(np.array(beta))
    Q = 0.5 * rho * V**2
    area = p.K ** (2.0 / 3.0)
    return np.array([Q * area * float(C_X), Q * area * float(C_Y), Q * p.K * float(C_n)])


def n_term(
    p: AirshipParams,
    aero: AeroModel,
    rho: float,
    nu: npt.ArrayLike,
    nu_r: npt.ArrayLike,
) -> FloatArray:
    """The nonlinear term ``N(nu) = C_RB(nu) nu + C_A(nu_r) nu_r - F_a(nu_r)`` of (2).

    Parameters
    ----------
    p : AirshipParams
    aero : AeroModel
    rho : float
        Air density, kg/m^3.
    nu, nu_r : array_like, shape (3,)
        Body and air-relative body velocity (m/s, m/s, rad/s).

    Returns
    -------
    numpy.ndarray, shape (3,)
        N, N, N m.
    """
    nu_a = np.asarray(nu, dtype=np.float64)
    nu_r_a = np.asarray(nu_r, dtype=np.float64)
    return np.asarray(
        coriolis_rb(p, nu_a) @ nu_a
        + coriolis_a(p, nu_r_a) @ nu_r_a
        - aero_force(p, aero, rho, nu_r_a),
        dtype=np.float64,
    )


def J(psi: float) -> FloatArray:
    """Rotation from body to earth frame of (1).

    Parameters
    ----------
    psi : float
        Heading, rad.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``[[cos psi, -sin psi, 0], [sin psi, cos psi, 0], [0, 0, 1]]``.
    """
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def j_dot_nu(psi: float, nu: npt.ArrayLike) -> FloatArray:
    """``J_dot(psi) nu = r [-u sin psi - v cos psi, u cos psi - v sin psi, 0]``.

    Parameters
    ----------
    psi : float
        Heading, rad.
    nu : array_like, shape (3,)
        Body velocity (m/s, m/s, rad/s).

    Returns
    -------
    numpy.ndarray, shape (3,)
        m/s^2, m/s^2, rad/s^2.
    """
    nu_a = np.asarray(nu, dtype=np.float64)
    r = float(nu_a[2])
    c, s = math.cos(psi), math.sin(psi)
    J_dot = r * np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])
    return np.asarray(J_dot @ nu_a, dtype=np.float64)


def wrap(angle: float) -> float:
    """Wrap an angle (rad) to (-pi, pi]."""
    w = (angle + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w <= -math.pi else w


@dataclass(frozen=True, slots=True)
class WindAt:
    """The wind an airship meets at one instant (what :func:`plant_rhs` needs).

    Attributes
    ----------
    w, w_dot : numpy.ndarray, shape (2,)
        The wind that moves with the earth (uniform parts plus a field; earth frame, m/s)
        and its partial time derivative (m/s^2).
    grad : numpy.ndarray, shape (2, 2)
        Its gradient ``d w_i / d x_j`` (1/s): the rate along the path is
        ``w_dot + grad eta_dot`` and the air's acceleration (the Froude-Krylov force's)
        ``a_w = w_dot + grad w``.
    g, g_dot : numpy.ndarray, shape (2,)
        The body-axis turbulence (m/s) and its rate along the path (m/s^2); frozen
        turbulence accelerates no air parcel, so it adds nothing to ``a_w``.
    """

    w: FloatArray
    w_dot: FloatArray
    grad: FloatArray
    g: FloatArray
    g_dot: FloatArray

    @classmethod
    def constant(cls, wind: tuple[float, float]) -> WindAt:
        """A constant uniform wind, no turbulence."""
        zero = np.zeros(2)
        return cls(np.array(wind, dtype=np.float64), zero, np.zeros((2, 2)), zero, zero)


def skew_r(r: float) -> FloatArray:
    """``S(r)``, with ``J_dot = J S(r)`` for the yaw rotation (3 x 3)."""
    return np.array([[0.0, -r, 0.0], [r, 0.0, 0.0], [0.0, 0.0, 0.0]])


def plant_rhs(
    t: float,
    state: npt.ArrayLike,
    tau: npt.ArrayLike,
    p: AirshipParams,
    aero: AeroModel,
    rho: float,
    disturbance: Disturbance,
    wind: tuple[float, float] | WindAt = (0.0, 0.0),
) -> FloatArray:
    """Right-hand side of (1)-(2) with the wind: ``d/dt [eta, nu]``.

    ``M nu_dot = tau + tau_d(t) - C_RB(nu) nu - C_A(nu_r) nu_r + F_a(nu_r)
    + M_A nu_w_dot + rho K [R^T a_w, 0]`` (Fossen 2021 sec. 10.3 with Thomasson 2000's
    fluid-inertia terms; docs/model.md) solved with :func:`numpy.linalg.solve` (after
    diagonal equilibration), where ``nu_w = J(psi)^T [w, 0] + [g, 0]``, ``nu_r = nu - nu_w``,
    ``nu_w_dot = J^T [w_dot + grad eta_dot, 0] - S(r) J^T [w, 0] + [g_dot, 0]``,
    ``a_w = w_dot + grad w`` and ``M_A = diag(m_u, m_v, I_r)``. Without wind the last two
    terms vanish and the equations are the still-air ones.

    Parameters
    ----------
    t : float
        Time, s (the disturbance's argument).
    state : array_like, shape (6,)
        ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s).
    tau : array_like, shape (3,)
        Control force and moment (N, N, N m).
    p : AirshipParams
        The plant.
    aero : AeroModel
        Aerodynamic coefficients.
    rho : float
        Air density, kg/m^3.
    disturbance : Disturbance
        ``tau_d(t)``.
    wind : tuple of 2 floats or WindAt
        A constant earth-frame wind ``(w_x, w_y)``, m/s, or the wind met at ``t``.

    Returns
    -------
    numpy.ndarray, shape (6,)
        ``[x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot]``.
    """
    x = np.asarray(state, dtype=np.float64)
    psi = float(x[2])
    nu = x[3:6]
    Jm = J(psi)
    here = wind if isinstance(wind, WindAt) else WindAt.constant(wind)
    w3 = np.array([here.w[0], here.w[1], 0.0])
    nu_w_uniform = Jm.T @ w3
    nu_w = nu_w_uniform + np.array([here.g[0], here.g[1], 0.0])
    nu_r = nu - nu_w
    tau_d = disturbance.force(t)
    rhs = np.asarray(tau, dtype=np.float64) + tau_d - n_term(p, aero, rho, nu, nu_r)
    if np.any(w3 != 0.0) or np.any(here.w_dot != 0.0) or np.any(here.g != 0.0):
        eta_dot_xy = (Jm @ nu)[:2]
        along = here.w_dot + here.grad @ eta_dot_xy  # d/dt of w at the moving airship
        a_w = here.w_dot + here.grad @ here.w  # the air's own acceleration
        nu_w_dot = (
            Jm.T @ np.array([along[0], along[1], 0.0]) - skew_r(float(nu[2])) @ nu_w_uniform
            + np.array([here.g_dot[0], here.g_dot[1], 0.0])
        )  # fmt: skip
        M_A = np.diag([p.m_u, p.m_v, p.I_r])
        rhs = rhs + M_A @ nu_w_dot + rho * p.K * (Jm.T @ np.array([a_w[0], a_w[1], 0.0]))
    # M is symmetric positive definite but badly scaled (kg against kg m^2), and LU with
    # partial pivoting is not scaling invariant: solve the Jacobi-equilibrated system
    # (D M D) y = D rhs, nu_dot = D y, D = diag(M)^(-1/2), so every component is accurate.
    M = mass_matrix(p)
    D = 1.0 / np.sqrt(np.diag(M))
    nu_dot = D * np.linalg.solve(M * np.outer(D, D), D * rhs)
    return np.concatenate([Jm @ nu, nu_dot])


class WindPath:
    """The wind one run meets, in NumPy: the uniform parts and the run's turbulence.

    Written from :mod:`stratoship.wind.turbulence` (its reference functions), independent
    of the engine's lane code. :meth:`sample` is called at each controller sample (it draws
    the next turbulence sample where one is due, at the air-relative speed of that
    instant); :meth:`at` gives the wind at a time of the current step.

    Parameters
    ----------
    wind : Wind
    key : int
        The run's noise key (:func:`stratoship.wind.run_keys`).
    dt : float
        Controller sample time, s.
    """

    def __init__(
        self, wind: Wind, key: int, dt: float, field: tuple[FloatArray, FloatArray] | None = None
    ) -> None:
        self.wind = wind
        self.field = field
        self.key = int(key)
        self.dt = dt
        self.turb = wind.turbulence if wind.has_turbulence else None
        self.every = self.turb.every(dt) if self.turb is not None else 1
        self.x = np.zeros(3)
        self.g_now = np.zeros(2)
        self.g_next = np.zeros(2)
        self.t0 = 0.0

    def sample(self, k: int, state: FloatArray) -> None:
        """At sample ``k``: make the next turbulence sample current where one is due."""
        turb = self.turb
        if turb is None or k % self.every != 0:
            return
        j = k // self.every
        if k == 0:
            self.x = stationary(normals(self.key, 0))
            self.g_now = np.array(outputs(turb.sigma, self.x))
        else:
            self.g_now = self.g_next
        self.t0 = k * self.dt
        here = self.at(self.t0, state)
        nu_r = state[3:6] - (J(float(state[2])).T @ np.array([*here.w, 0.0]))
        speed = max(math.hypot(nu_r[0] - self.g_now[0], nu_r[1] - self.g_now[1]),
                    turb.min_airspeed)  # fmt: skip
        delta = speed * self.every * self.dt / turb.scale_length
        a, q_u, l11, l21, l22 = transition(delta)
        z = normals(self.key, j + 1)
        x_u, x1, x2 = self.x
        self.x = np.array(
            [a * x_u + q_u * z[0], a * x1 + l11 * z[1], delta * a * x1 + a * x2 + l21 * z[1]
             + l22 * z[2]]
        )  # fmt: skip
        self.g_next = np.array(outputs(turb.sigma, self.x))

    def at(self, t: float, state: FloatArray) -> WindAt:
        """The wind met at time ``t`` (of the current turbulence interval) at ``state``'s
        position."""
        times = np.array([t])
        w = self.wind.velocity(times)[0]
        w_dot = self.wind.rate(times)[0]
        grad = np.zeros((2, 2))
        if self.field is not None:
            f_w, f_t, f_grad = field_sample(self.field[0], self.field[1], t, float(state[0]),
                                            float(state[1]))  # fmt: skip
            w, w_dot, grad = w + f_w, w_dot + f_t, f_grad
        if self.turb is None:
            zero = np.zeros(2)
            return WindAt(w, w_dot, grad, zero, zero)
        interval = self.every * self.dt
        theta = (t - self.t0) / interval
        slope = self.g_next - self.g_now
        return WindAt(w, w_dot, grad, self.g_now + theta * slope, slope / interval)


def field_sample(
    uv: FloatArray, grid: FloatArray, t: float, x: float, y: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A gridded wind field at (t, x, y): its value, partial time derivative and gradient.

    Trilinear interpolation in (x, y, t) on the uniform grid ``grid`` = (x0, dx, nx, y0, dy,
    ny, t0, dt, nt), held at the edge outside it (where its derivative across the edge is
    zero); the derivatives are those of the interpolant in the cell.

    Returns
    -------
    w : numpy.ndarray, shape (2,)
        m/s.
    w_t : numpy.ndarray, shape (2,)
        m/s^2.
    grad : numpy.ndarray, shape (2, 2)
        ``d w_i / d x_j``, 1/s.
    """
    cells = []
    for q, q0, step, n in ((x, grid[0], grid[1], grid[2]), (y, grid[3], grid[4], grid[5]),
                           (t, grid[6], grid[7], grid[8])):  # fmt: skip
        f = (q - q0) / step
        inside = 0.0 < f < n - 1
        f = min(max(f, 0.0), n - 1.0)
        i = min(int(f), int(n) - 2)
        cells.append((i, f - i, 1.0 / step if inside else 0.0))
    (i, a, sx), (j, b, sy), (k, c, st) = cells
    cube = uv[i : i + 2, j : j + 2, k : k + 2, :]  # (2, 2, 2, 2): x, y, t, component
    wx = np.array([1.0 - a, a])
    wy = np.array([1.0 - b, b])
    wt = np.array([1.0 - c, c])
    diff = np.array([-1.0, 1.0])
    value = np.einsum("i,j,k,ijkc->c", wx, wy, wt, cube)
    d_t = np.einsum("i,j,k,ijkc->c", wx, wy, diff, cube) * st
    d_x = np.einsum("i,j,k,ijkc->c", diff, wy, wt, cube) * sx
    d_y = np.einsum("i,j,k,ijkc->c", wx, diff, wt, cube) * sy
    return value, d_t, np.column_stack([d_x, d_y])


def eta_ddot(state: npt.ArrayLike, nu_dot: npt.ArrayLike) -> FloatArray:
    """Earth-frame acceleration ``eta_ddot = J_dot nu + J nu_dot``.

    Parameters
    ----------
    state : array_like, shape (6,)
        ``[x, y, psi, u, v, r]``.
    nu_dot : array_like, shape (3,)
        Body acceleration (m/s^2, m/s^2, rad/s^2).

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    x = np.asarray(state, dtype=np.float64)
    psi = float(x[2])
    return np.asarray(
        j_dot_nu(psi, x[3:6]) + J(psi) @ np.asarray(nu_dot, dtype=np.float64), dtype=np.float64
    )


# --------------------------------------------------------------------------- controllers


def sig(x: npt.ArrayLike, k: float) -> FloatArray:
    """``sig(x)^k = sign(x) |x|^k``, elementwise (the real, odd power of (18), (23))."""
    arr = np.asarray(x, dtype=np.float64)
    return np.asarray(np.sign(arr) * np.abs(arr) ** k, dtype=np.float64)


def switch(s: npt.ArrayLike, phi: npt.ArrayLike) -> FloatArray:
    """``sign(s)`` where ``phi == 0``, the boundary layer ``sat(s / phi)`` where ``phi > 0``."""
    s_a = np.asarray(s, dtype=np.float64)
    phi_a = np.broadcast_to(np.asarray(phi, dtype=np.float64), s_a.shape)
    safe = np.where(phi_a > 0.0, phi_a, 1.0)
    return np.asarray(np.where(phi_a > 0.0, np.clip(s_a / safe, -1.0, 1.0), np.sign(s_a)))


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """What a control law computes at one sample.

    Attributes
    ----------
    s : numpy.ndarray, shape (3,)
        Sliding variable (or what the law reports in its place).
    a : numpy.ndarray, shape (3,)
        Earth-frame acceleration command (m/s^2, m/s^2, rad/s^2), ``-f_hat`` and the
        feed-forward ``eta_d_ddot`` included (zeros for a law that outputs a force).
    tau : numpy.ndarray, shape (3,)
        Body force and moment before actuator limits (N, N, N m).
    f_hat : numpy.ndarray, shape (3,)
        The law's estimate of f (zeros for laws without one).
    """

    s: FloatArray
    a: FloatArray
    tau: FloatArray
    f_hat: FloatArray


def observe(
    k: int,
    dt: float,
    state: npt.ArrayLike,
    ref: npt.ArrayLike,
    e_dot_prev: npt.ArrayLike,
) -> Observation:
    """What a law sees at sample ``k``: the errors in the tracking form.

    ``e = eta - eta_d`` (yaw wrapped), ``e_dot = J nu - eta_d_dot``.

    Parameters
    ----------
    k : int
        Sample index (``t = k dt``).
    dt : float
        Sample time, s.
    state : array_like, shape (6,)
        ``[x, y, psi, u, v, r]``.
    ref : array_like, shape (9,)
        ``eta_d, eta_d_dot, eta_d_ddot`` at this sample.
    e_dot_prev : array_like, shape (3,)
        ``e_dot`` at the previous sample (zeros at k = 0).

    Returns
    -------
    Observation
    """
    x = np.asarray(state, dtype=np.float64)
    r = np.asarray(ref, dtype=np.float64)
    eta = x[0:3].copy()
    nu = x[3:6].copy()
    e = eta - r[0:3]
    e[2] = wrap(float(eta[2] - r[2]))
    e_dot = J(float(eta[2])) @ nu - r[3:6]
    return Observation(
        t=k * dt, dt=dt, k=k, eta=eta, nu=nu, e=e, e_dot=e_dot,
        e_dot_prev=np.asarray(e_dot_prev, dtype=np.float64).copy(), eta_d=r[0:3].copy(),
        eta_d_dot=r[3:6].copy(), eta_d_ddot=r[6:9].copy(),
    )  # fmt: skip


def force(
    law: ControlLaw,
    out: OracleOutput,
    obs: Observation,
    *,
    nominal: AirshipParams,
    aero: AeroModel,
    rho: float,
) -> ControlOutput:
    """The body force from a law's output, in vector form (before actuator limits).

    ``a = a_law + eta_d_ddot`` (the feed-forward) and, by the law's mapping,
    ``tau = M_hat J^T (a - J_dot nu) + N_hat(nu)`` ("model"; nominal parameters, no wind),
    ``tau = M_hat J^T (a - J_dot nu)`` ("inertia"), ``tau = J^T (a - J_dot nu)``
    ("identity"), the law's own tau ("force") or 0 ("zero").
    """
    psi = float(obs.eta[2])
    mapping = law.mapping
    zero = np.zeros(3)
    if mapping == "zero":
        return ControlOutput(np.asarray(out.s), zero.copy(), zero.copy(), np.asarray(out.f_hat))
    if mapping == "force":
        if out.tau is None:
            raise ValueError(f"law {law.name!r} has the 'force' mapping but its oracle gave no tau")
        return ControlOutput(
            np.asarray(out.s), zero.copy(), np.asarray(out.tau, dtype=np.float64),
            np.asarray(out.f_hat),
        )  # fmt: skip
    a = np.asarray(out.a, dtype=np.float64) + obs.eta_d_ddot
    b = J(psi).T @ (a - j_dot_nu(psi, obs.nu))
    if mapping == "identity":
        tau = b
    else:
        tau = mass_matrix(nominal) @ b
        if mapping == "model":
            tau = tau + n_term(nominal, aero, rho, obs.nu, obs.nu)
    return ControlOutput(
        np.asarray(out.s, dtype=np.float64), a, np.asarray(tau, dtype=np.float64),
        np.asarray(out.f_hat, dtype=np.float64),
    )  # fmt: skip


# --------------------------------------------------------------------------- closed loop


@dataclass(frozen=True, slots=True)
class ReferenceResult:
    """Output of :func:`simulate_reference` (one run).

    Attributes
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Times of the kept rows, s (``n_steps + 1`` rows for ``Trajectories(every=1)``).
    trajectory : numpy.ndarray, shape (n_rows, len(CHANNELS))
        Logged signals in the order of :data:`stratoship.engine.CHANNELS`; NaN after a
        failure.
    status : int
        0 completed, 1 diverged, 2 non-finite (as :class:`stratoship.engine.Status`).
    steps : int
        Plant steps completed.
    channels : tuple of str
        The columns of ``trajectory`` (:data:`stratoship.engine.CHANNELS`, then the
        actuators' channels with a layout).
    actuator_metrics : dict of str to float, optional
        With a layout, :data:`stratoship.engine.config.ACTUATOR_METRICS`.
    """

    t: FloatArray
    trajectory: FloatArray
    status: int
    steps: int
    channels: tuple[str, ...] = CHANNELS
    actuator_metrics: dict[str, float] | None = None


def _rk4_step(
    t: float,
    state: FloatArray,
    tau: FloatArray,
    h: float,
    p: AirshipParams,
    aero: AeroModel,
    rho: float,
    disturbance: Disturbance,
    path: WindPath,
) -> FloatArray:
    """One classic RK4 step of :func:`plant_rhs` with tau held, the wind at each stage's time
    and position."""

    def f(time: float, x: FloatArray) -> FloatArray:
        return plant_rhs(time, x, tau, p, aero, rho, disturbance, path.at(time, x))

    k1 = f(t, state)
    k2 = f(t + 0.5 * h, state + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, state + 0.5 * h * k2)
    k4 = f(t + h, state + h * k3)
    return np.asarray(state + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), dtype=np.float64)


# --------------------------------------------------------------------------- actuators


def actuator_force(
    layout: ActuatorLayout, thrust: npt.ArrayLike, angle: npt.ArrayLike, fin_force: npt.ArrayLike
) -> FloatArray:
    """The body force the actuators make (N, N, N m).

    ``sum_i T_i [cos a_i, sin a_i, x_i sin a_i - y_i cos a_i] + sum_f [0, F_f, x_f F_f]``.

    Parameters
    ----------
    layout : ActuatorLayout
    thrust, angle : array_like, shape (n_propellers,)
        Thrust (N) and angle (rad) of each propeller.
    fin_force : array_like, shape (n_fins,)
        Each fin's side force, N.

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    T = np.asarray(thrust, dtype=np.float64)
    a = np.asarray(angle, dtype=np.float64)
    F = np.asarray(fin_force, dtype=np.float64)
    x = np.array([p.x for p in layout.propellers])
    y = np.array([p.y for p in layout.propellers])
    x_f = np.array([f.x for f in layout.fins])
    f_x = T * np.cos(a)
    f_y = T * np.sin(a)
    return np.array(
        [np.sum(f_x), np.sum(f_y) + np.sum(F), np.sum(x * f_y - y * f_x) + np.sum(x_f * F)]
    )


class ActuatorPlant:
    """The actuators of one run in the reference path: states, allocation, power, metrics.

    The propellers start idle (``T = 0``) at the centre of their angle range, as in the
    engine (:mod:`stratoship.engine.actuator_lanes`).

    Parameters
    ----------
    layout : ActuatorLayout
    rho : float
        Air density, kg/m^3.
    """

    def __init__(self, layout: ActuatorLayout, rho: float) -> None:
        self.layout = layout
        self.rho = float(rho)
        self.pack: AllocationPack = allocation_pack(layout)
        self.apack: AllocationPack = angle_pack(self.pack)
        self.x = np.array([q.x for q in layout.propellers], dtype=np.float64)
        self.y = np.array([q.y for q in layout.propellers], dtype=np.float64)
        n_p = layout.n_propellers
        self.dyn: DynamicsPack = (
            dynamics_pack(layout) if n_p else DynamicsPack(*([np.zeros(0)] * 8))
        )
        self.thrust = np.zeros(n_p)
        self.angle = np.asarray(self.pack.act_centre[:n_p], dtype=np.float64).copy()
        self.thrust_cmd = np.zeros(n_p)
        self.angle_cmd = self.angle.copy()
        self.delta = np.zeros(layout.n_fins)
        self.fin_force = np.zeros(layout.n_fins)
        self.fin_gain = np.array([f.area * f.C_L_delta for f in layout.fins])
        self.demand = np.zeros(3)
        self.residual = np.zeros(3)
        self.saturated = 0.0
        self.power = 0.0
        self.n_sat = 0
        self.peak_fraction = 0.0
        self.energy = 0.0
        self.peak_power = 0.0

    def sample(self, k: int, dt: float, demand: FloatArray, nu_r: FloatArray) -> FloatArray:
        """Allocate ``demand`` at sample ``k`` (air-relative velocity ``nu_r``); update the
        power and the metrics; return the force the actuators deliver now."""
        Q = 0.5 * self.rho * float(np.hypot(nu_r[0], nu_r[1])) ** 2
        dyn = self.dyn
        alloc, self.angle_cmd = allocate_rate_aware(
            self.pack, self.apack, demand, Q=Q, angle=self.angle, dt=dt, dyn=dyn,
            x=self.x, y=self.y,
        )  # fmt: skip
        self.thrust_cmd = np.clip(alloc.thrust, dyn.T_min, dyn.T_max)
        self.delta = alloc.delta.copy()
        self.fin_force = Q * self.fin_gain * self.delta
        self.demand = np.asarray(demand, dtype=np.float64).copy()
        self.residual = self.demand - alloc.tau
        self.saturated = 1.0 if alloc.status != 0 else 0.0
        self.n_sat += int(alloc.status != 0)
        if self.layout.n_propellers:
            P = float(np.sum(propeller_power(self.layout, self.thrust, self.angle, nu_r,
                                             self.rho)))  # fmt: skip
            frac = float(np.max(np.abs(self.thrust) / dyn.T_max))
        else:
            P, frac = 0.0, 0.0
        self.peak_fraction = max(self.peak_fraction, frac)
        if k > 0:
            self.energy += 0.5 * (self.power + P) * dt
        self.power = P
        self.peak_power = max(self.peak_power, P)
        return self.force(self.thrust, self.angle)

    def force(self, thrust: FloatArray, angle: FloatArray) -> FloatArray:
        """The body force at propeller states ``thrust``, ``angle`` (the fins' held)."""
        return actuator_force(self.layout, thrust, angle, self.fin_force)

    def derivative(self, thrust: FloatArray, angle: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(A1)-(A2) at ``thrust``, ``angle`` with the held commands."""
        return actuator_derivative(self.dyn, thrust, angle, self.thrust_cmd, self.angle_cmd)

    def row(self) -> FloatArray:
        """The log's actuator channels now (:func:`stratoship.engine.config.actuator_channels`)."""
        per_prop = np.column_stack(
            [self.thrust_cmd, self.thrust, self.angle_cmd, self.angle]
        ).ravel()
        return np.concatenate(
            [self.demand, self.residual, [self.saturated, self.power], per_prop, self.delta]
        )

    def metrics(self, samples: int, dt: float) -> dict[str, float]:
        """:data:`stratoship.engine.config.ACTUATOR_METRICS` over ``samples`` samples."""
        t_run = (samples - 1) * dt
        values = (
            self.n_sat / samples, self.peak_fraction, self.energy / J_PER_KWH,
            self.energy / t_run * DAY_S / J_PER_KWH if t_run > 0.0 else math.nan,
            self.peak_power / 1000.0,
        )  # fmt: skip
        return dict(zip(ACTUATOR_METRICS, values, strict=True))


def _rk4_step_actuated(
    t: float,
    state: FloatArray,
    plant_act: ActuatorPlant,
    h: float,
    p: AirshipParams,
    aero: AeroModel,
    rho: float,
    disturbance: Disturbance,
    path: WindPath,
) -> FloatArray:
    """One classic RK4 step of the airship and its actuator states together: the force at
    each stage is what the actuators deliver from that stage's states (commands held)."""
    n_p = plant_act.thrust.shape[0]

    def f(time: float, z: FloatArray) -> FloatArray:
        x, T, a = z[:6], z[6 : 6 + n_p], z[6 + n_p :]
        tau = plant_act.force(T, a)
        dT, da = plant_act.derivative(T, a)
        dx = plant_rhs(time, x, tau, p, aero, rho, disturbance, path.at(time, x))
        return np.concatenate([dx, dT, da])

    z = np.concatenate([state, plant_act.thrust, plant_act.angle])
    k1 = f(t, z)
    k2 = f(t + 0.5 * h, z + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, z + 0.5 * h * k2)
    k4 = f(t + h, z + h * k3)
    z = z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    dyn = plant_act.dyn
    plant_act.thrust = np.clip(z[6 : 6 + n_p], dyn.T_min, dyn.T_max)
    plant_act.angle = np.clip(z[6 + n_p :], dyn.alpha_min, dyn.alpha_max)
    return np.asarray(z[:6], dtype=np.float64)


def simulate_reference(
    *,
    plant: AirshipParams,
    nominal: AirshipParams,
    controller: ControlLaw,
    aero: AeroModel,
    disturbance: Disturbance,
    eta0: npt.ArrayLike,
    nu0: npt.ArrayLike,
    eta_d: npt.ArrayLike,
    rho: float,
    duration: float,
    dt: float = 0.01,
    substeps: int = 1,
    wind: Wind | tuple[float, float] = (0.0, 0.0),
    limits: Limits | None = None,
    tolerances: Tolerances | None = None,
    save: SavePolicy | None = None,
    reference: Reference | None = None,
    seed: int = 0,
    run: int = 0,
    actuators: ActuatorLayout | None = None,
) -> ReferenceResult:
    """Simulate ONE closed-loop run with the kernel's semantics, in plain NumPy.

    Per controller sample ``t_k = k dt``, k = 0..n: the law's NumPy oracle
    (:meth:`stratoship.control.base.ControlLaw.oracle`) reads the exact state and the
    reference (:func:`observe`) and gives its command, :func:`force` maps it to ``tau``,
    tau is clipped to ``limits.tau_max``, the oracle updates its state, the row is logged,
    and (k < n) the plant takes ``substeps`` RK4 steps of length ``dt / substeps`` with tau
    held. The logged ``f = eta_ddot - a`` uses the true ``eta_ddot`` at ``t_k``.

    Parameters
    ----------
    plant : AirshipParams
        The true airship.
    nominal, controller, aero, disturbance, eta0, nu0, eta_d, rho, duration, dt, substeps, wind
        As :func:`stratoship.engine.run_batch` (``eta0, nu0, eta_d`` of shape (3,)).
    limits : Limits, optional
        Actuator clipping and the divergence thresholds (same tests as the kernel).
    tolerances : Tolerances, optional
        Accepted for signature parity with ``run_batch``; the reference computes no metrics.
    save : SavePolicy, optional
        :class:`Trajectories` (default, every sample) or :class:`MetricsOnly` (no rows).
    reference : Reference, optional
        What the run follows, laid out about ``eta_d`` (default: ``eta_d`` held); a
        weathervaning :class:`~stratoship.guidance.WatchCircle` takes its heading from the
        wind at the airship, filtered as the engine does (its own NumPy lines here).
    seed, run : int
        The campaign's root seed and this run's index: its turbulence
        (:func:`stratoship.wind.run_keys`), as the engine's.
    actuators : ActuatorLayout, optional
        The propellers and fins (:class:`ActuatorPlant`): the clipped force is allocated at
        each sample (:func:`stratoship.actuators.allocate`, the NumPy allocation) and the
        plant feels what the actuators deliver from their states, integrated with the
        airship by the same RK4 steps.

    Returns
    -------
    ReferenceResult
    """
    del tolerances  # no online metrics in the reference path
    limits = Limits() if limits is None else limits
    save = Trajectories() if save is None else save
    reference = FixedTarget() if reference is None else reference
    if not isinstance(plant, AirshipParams):
        raise TypeError("simulate_reference simulates one run: plant must be AirshipParams")
    n_steps = round(duration / dt)
    if n_steps < 1 or not math.isclose(n_steps * dt, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(
            f"simulation.duration must be a whole number of steps dt={dt!r}, got {duration!r}"
        )
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"simulation.substeps must be an integer >= 1, got {substeps!r}")
    every = 0 if isinstance(save, MetricsOnly) else save.every
    n_rows = n_steps // every + 1 if every > 0 else 0
    channels = CHANNELS
    act_plant = None
    if actuators is not None:
        act_plant = ActuatorPlant(actuators, rho)
        channels = CHANNELS + actuator_channels(
            tuple(q.name for q in actuators.propellers), tuple(q.name for q in actuators.fins)
        )
    n_ch = len(channels)
    trajectory = np.full((n_rows, n_ch), np.nan)
    times = np.arange(n_rows, dtype=np.float64) * (dt * every) if every > 0 else np.zeros(0)
    tau_max = np.array(limits.tau_max, dtype=np.float64)
    target = np.asarray(eta_d, dtype=np.float64).reshape(3)
    times = np.arange(n_steps + 1, dtype=np.float64) * dt
    refs = (
        reference.table(times, target, eta0=eta0, nu0=nu0)
        if reference.needs_start
        else reference.table(times, target)
    )
    state = np.concatenate(
        [
            np.asarray(eta0, dtype=np.float64).reshape(3),
            np.asarray(nu0, dtype=np.float64).reshape(3),
        ]
    )
    ctx = LawContext(
        nominal=nominal, aero=aero, rho=float(rho), dt=float(dt),
        eta_d=(float(target[0]), float(target[1]), float(target[2])),
        tracking=bool(reference.tracking),
    )  # fmt: skip
    oracle = controller.oracle(ctx)
    h = dt / substeps
    e_dot_prev = np.zeros(3)
    status = 0
    steps = n_steps
    col = _COLUMN
    wind_model = wind if isinstance(wind, Wind) else Wind.constant(wind)
    fields = None
    if wind_model.field is not None:
        uv, grid = wind_model.field.draw(seed, [run])
        fields = (uv[0], grid)
    path = WindPath(wind_model, int(run_keys(seed, [run])[0]), float(dt), fields)
    # a weathervaning watch circle: the heading from the filtered wind at the airship
    gain = vane_gain(reference, float(dt))
    vane_psi = float(target[2])
    w_f = np.zeros(2)

    for k in range(n_steps + 1):
        t = k * dt
        ref_k = refs[k]
        if gain > 0.0:
            ref_k = ref_k.copy()
            ref_k[2] = vane_psi
        obs = observe(k, dt, state, ref_k, e_dot_prev)
        raw = oracle.command(obs)
        out = force(controller, raw, obs, nominal=nominal, aero=aero, rho=rho)
        tau = np.clip(out.tau, -tau_max, tau_max)
        oracle.update(obs, raw)
        e_dot_prev = obs.e_dot
        path.sample(k, state)
        if gain > 0.0:
            here = path.at(t, state)
            g3 = np.array([here.g[0], here.g[1], 0.0])
            w_k = here.w + (J(float(state[2])) @ g3)[:2]  # what the log's wind_x, wind_y say
            w_f = w_k.copy() if k == 0 else w_f + gain * (w_k - w_f)
            if math.hypot(w_f[0], w_f[1]) >= VANE_MIN_WIND:
                vane_psi = math.atan2(-w_f[1], -w_f[0])
        if act_plant is not None:
            here = path.at(t, state)
            g3 = np.array([here.g[0], here.g[1], 0.0])
            nu_r = state[3:6] - J(float(state[2])).T @ np.array([here.w[0], here.w[1], 0.0]) - g3
            tau = act_plant.sample(k, dt, tau, nu_r)

        if every > 0 and k % every == 0:
            here = path.at(t, state)
            nu_dot = plant_rhs(t, state, tau, plant, aero, rho, disturbance, here)[3:6]
            f_true = eta_ddot(state, nu_dot) - out.a
            row = trajectory[k // every]
            row[col["x"] : col["r"] + 1] = state
            row[col["tau_u"] : col["tau_r"] + 1] = tau
            row[col["a_x"] : col["a_psi"] + 1] = out.a
            row[col["s_x"] : col["s_psi"] + 1] = out.s
            row[col["V"]] = 0.5 * float(out.s @ out.s)
            row[col["f_hat_x"] : col["f_hat_psi"] + 1] = out.f_hat
            row[col["f_x"] : col["f_psi"] + 1] = f_true
            row[col["e_x"] : col["e_psi"] + 1] = obs.e
            Jm = J(float(state[2]))
            g3 = np.array([here.g[0], here.g[1], 0.0])
            row[col["wind_x"] : col["wind_y"] + 1] = here.w + (Jm @ g3)[:2]
            nu_r = state[3:6] - Jm.T @ np.array([here.w[0], here.w[1], 0.0]) - g3
            row[col["airspeed"]] = math.hypot(nu_r[0], nu_r[1])
            row[col["turb_u"] : col["turb_v"] + 1] = here.g
            if act_plant is not None:
                row[len(CHANNELS) :] = act_plant.row()

        if k == n_steps:
            break
        for sub in range(substeps):
            if act_plant is not None:
                state = _rk4_step_actuated(t + sub * h, state, act_plant, h, plant, aero, rho,
                                           disturbance, path)  # fmt: skip
            else:
                state = _rk4_step(t + sub * h, state, tau, h, plant, aero, rho, disturbance,
                                  path)  # fmt: skip
        if not np.all(np.isfinite(state)):
            status = 2
        elif math.hypot(state[3], state[4]) > limits.max_speed or abs(state[5]) > (
            limits.max_yaw_rate
        ):
            status = 1
        if status != 0:
            steps = k
            if every > 0:
                first = -(-(k + 1) // every)  # rows at or after the failed step's end
                trajectory[first:] = np.nan
            break
    samples = steps + 1  # the samples the controller ran: 0 .. steps
    return ReferenceResult(
        t=times, trajectory=trajectory, status=status, steps=steps, channels=channels,
        actuator_metrics=None if act_plant is None else act_plant.metrics(samples, dt),
    )  # fmt: skip
