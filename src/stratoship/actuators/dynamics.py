"""Actuator dynamics: thrust lag with a rate limit, a rate-limited swivel within its stops.

Each propeller carries two states, its thrust ``T`` (N) and its angle ``alpha`` (rad), both
first-order lags whose rate saturates (a continuous-time form, meant to be integrated with
the plant by RK4 later)::

    T_dot     = clip((T_cmd - T) / tau_T, -rate, rate)                        (A1)
    alpha_dot = clip((alpha_cmd - alpha) / tau_alpha, -slew, slew)            (A2)

``tau_T`` is the thrust time constant, ``rate`` the thrust-rate limit (N/s), ``tau_alpha``
the swivel servo's time constant and ``slew`` its slew-rate limit (rad/s). With the command
held over a step (zero-order hold), (A1)-(A2) have the closed-form solution of
:func:`lag_rate_step`: a ramp at the rate limit while ``|x_cmd - x| > rate tau``, then the
exponential approach, so the discrete step is exact for any ``dt``. The angle stays within
``[angle_min, angle_max]``: the stops are hard (no wrap through +-pi), a command inside
them is approached monotonically, and the step clips to them anyway.

Plain NumPy (arrays of propellers) and numba scalar kernels (:func:`lag_rate_step_scalar`,
:func:`lag_rate_derivative_scalar`, :func:`actuator_step_lane`) of the same formulas.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.actuators.layout import ActuatorLayout, VectoredPropeller

__all__ = [
    "DynamicsPack",
    "actuator_derivative",
    "actuator_step",
    "actuator_step_lane",
    "dynamics_pack",
    "lag_rate_derivative",
    "lag_rate_derivative_scalar",
    "lag_rate_step",
    "lag_rate_step_scalar",
]

FloatArray = npt.NDArray[np.float64]


class DynamicsPack(NamedTuple):
    """Each propeller's dynamics constants (:func:`dynamics_pack`), shape (n_propellers,).

    Attributes
    ----------
    tau_T : numpy.ndarray
        Thrust time constants, s.
    rate : numpy.ndarray
        Thrust-rate limits, N/s.
    T_min, T_max : numpy.ndarray
        Thrust limits, N.
    tau_alpha : numpy.ndarray
        Swivel time constants, s (1 for a fixed propeller, whose angle never moves).
    slew : numpy.ndarray
        Slew-rate limits, rad/s (0 for a fixed propeller).
    alpha_min, alpha_max : numpy.ndarray
        Angle limits, rad (a fixed propeller: its angle, twice; a full swivel: -inf, inf,
        its angle being continuous).
    """

    tau_T: FloatArray
    rate: FloatArray
    T_min: FloatArray
    T_max: FloatArray
    tau_alpha: FloatArray
    slew: FloatArray
    alpha_min: FloatArray
    alpha_max: FloatArray


def dynamics_pack(layout: ActuatorLayout) -> DynamicsPack:
    """The propellers' dynamics constants as arrays.

    Parameters
    ----------
    layout : ActuatorLayout

    Returns
    -------
    DynamicsPack
    """
    cols: list[list[float]] = []
    for p in layout.propellers:
        if isinstance(p, VectoredPropeller):
            # a full swivel's angle is continuous (it turns the short way round)
            lo, hi = (-math.inf, math.inf) if p.full_swivel else (p.angle_min, p.angle_max)
            ang = [p.angle_time_constant, p.slew_rate, lo, hi]
        else:
            ang = [1.0, 0.0, p.angle, p.angle]
        cols.append([p.time_constant, p.rate_limit, p.T_min, p.T_max, *ang])
    arr = np.array(cols, dtype=np.float64).reshape(len(cols), 8).T
    return DynamicsPack(*(np.ascontiguousarray(a) for a in arr))


def lag_rate_derivative(
    x: npt.ArrayLike, x_cmd: npt.ArrayLike, tau: npt.ArrayLike, rate: npt.ArrayLike
) -> FloatArray:
    """``x_dot = clip((x_cmd - x) / tau, -rate, rate)``, (A1)/(A2), elementwise.

    Parameters
    ----------
    x, x_cmd : array_like, shape (k,)
        State and command (N, or rad).
    tau : array_like, shape (k,)
        Time constants, s (> 0).
    rate : array_like, shape (k,)
        Rate limits (N/s, or rad/s; >= 0).

    Returns
    -------
    numpy.ndarray, shape (k,)
        The derivative (N/s, or rad/s).
    """
    r = np.asarray(rate, dtype=np.float64)
    raw = (np.asarray(x_cmd, dtype=np.float64) - np.asarray(x, dtype=np.float64)) / np.asarray(
        tau, dtype=np.float64
    )
    return np.clip(raw, -r, r)


def lag_rate_step(
    x: npt.ArrayLike,
    x_cmd: npt.ArrayLike,
    dt: float,
    tau: npt.ArrayLike,
    rate: npt.ArrayLike,
) -> FloatArray:
    """Exact solution of ``x_dot = clip((x_cmd - x) / tau, -rate, rate)`` over ``dt``.

    With ``e = x_cmd - x``: while ``|e| > rate tau`` the state ramps at ``rate``, for
    ``t_s = (|e| - rate tau) / rate``; then ``e`` decays as ``exp(-t / tau)``.

    Parameters
    ----------
    x, x_cmd : array_like, shape (k,)
        State and command held over the step.
    dt : float
        Step, s (>= 0).
    tau, rate : array_like, shape (k,)
        Time constants (s, > 0) and rate limits (>= 0).

    Returns
    -------
    numpy.ndarray, shape (k,)
        The state after ``dt``.
    """
    xv = np.asarray(x, dtype=np.float64)
    cmd = np.asarray(x_cmd, dtype=np.float64)
    tv = np.broadcast_to(np.asarray(tau, dtype=np.float64), xv.shape)
    rv = np.broadcast_to(np.asarray(rate, dtype=np.float64), xv.shape)
    out = np.empty(xv.shape)
    for i in np.ndindex(xv.shape):
        out[i] = _lag_rate_step_py(float(xv[i]), float(cmd[i]), dt, float(tv[i]), float(rv[i]))
    return out


def _lag_rate_step_py(x: float, x_cmd: float, dt: float, tau: float, rate: float) -> float:
    if rate <= 0.0:  # a state that cannot move (a fixed propeller's angle)
        return x
    e = x_cmd - x
    band = rate * tau
    if abs(e) > band:
        t_s = (abs(e) - band) / rate
        sign = 1.0 if e > 0.0 else -1.0
        if dt <= t_s:
            return x + sign * rate * dt
        return x_cmd - sign * band * math.exp(-(dt - t_s) / tau)
    return x_cmd - e * math.exp(-dt / tau)


@njit(cache=True)
def lag_rate_step_scalar(
    x: float, x_cmd: float, dt: float, tau: float, rate: float
) -> float:  # pragma: no cover  (compiled; tests/test_actuator_dynamics.py checks it)
    """Compiled scalar :func:`lag_rate_step`: the state after ``dt`` (same units as ``x``)."""
    if rate <= 0.0:  # a state that cannot move (a fixed propeller's angle)
        return x
    e = x_cmd - x
    band = rate * tau
    if abs(e) > band:
        t_s = (abs(e) - band) / rate
        sign = 1.0 if e > 0.0 else -1.0
        if dt <= t_s:
            return x + sign * rate * dt
        return x_cmd - sign * band * math.exp(-(dt - t_s) / tau)
    return x_cmd - e * math.exp(-dt / tau)


@njit(cache=True)
def lag_rate_derivative_scalar(
    x: float, x_cmd: float, tau: float, rate: float
) -> float:  # pragma: no cover
    """Compiled scalar (A1)/(A2): ``clip((x_cmd - x) / tau, -rate, rate)``."""
    d = (x_cmd - x) / tau
    if d > rate:
        return rate
    if d < -rate:
        return -rate
    return d


def actuator_derivative(
    dyn: DynamicsPack,
    thrust: npt.ArrayLike,
    angle: npt.ArrayLike,
    thrust_cmd: npt.ArrayLike,
    angle_cmd: npt.ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """The continuous-time derivative (A1)-(A2) of every propeller's states.

    Parameters
    ----------
    dyn : DynamicsPack
    thrust, angle : array_like, shape (n_propellers,)
        States, N and rad.
    thrust_cmd, angle_cmd : array_like, shape (n_propellers,)
        Commands (from the allocation), N and rad.

    Returns
    -------
    T_dot : numpy.ndarray, shape (n_propellers,)
        N/s.
    alpha_dot : numpy.ndarray, shape (n_propellers,)
        rad/s (0 for a fixed propeller).
    """
    cmd_T = np.clip(np.asarray(thrust_cmd, dtype=np.float64), dyn.T_min, dyn.T_max)
    cmd_a = np.clip(np.asarray(angle_cmd, dtype=np.float64), dyn.alpha_min, dyn.alpha_max)
    return (
        lag_rate_derivative(thrust, cmd_T, dyn.tau_T, dyn.rate),
        lag_rate_derivative(angle, cmd_a, dyn.tau_alpha, dyn.slew),
    )


def actuator_step(
    dyn: DynamicsPack,
    thrust: npt.ArrayLike,
    angle: npt.ArrayLike,
    thrust_cmd: npt.ArrayLike,
    angle_cmd: npt.ArrayLike,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """Every propeller's states after ``dt`` with the commands held (exact).

    Parameters
    ----------
    dyn : DynamicsPack
    thrust, angle : array_like, shape (n_propellers,)
        States, N and rad.
    thrust_cmd, angle_cmd : array_like, shape (n_propellers,)
        Commands, N and rad (clipped to the limits).
    dt : float
        Step, s.

    Returns
    -------
    thrust, angle : numpy.ndarray, shape (n_propellers,)
        The states after ``dt``, within their limits.
    """
    cmd_T = np.clip(np.asarray(thrust_cmd, dtype=np.float64), dyn.T_min, dyn.T_max)
    cmd_a = np.clip(np.asarray(angle_cmd, dtype=np.float64), dyn.alpha_min, dyn.alpha_max)
    T = np.clip(lag_rate_step(thrust, cmd_T, dt, dyn.tau_T, dyn.rate), dyn.T_min, dyn.T_max)
    a = lag_rate_step(angle, cmd_a, dt, dyn.tau_alpha, dyn.slew)
    return T, np.clip(a, dyn.alpha_min, dyn.alpha_max)


@njit(cache=True)
def actuator_step_lane(
    dyn: DynamicsPack,
    thrust: FloatArray,
    angle: FloatArray,
    thrust_cmd: FloatArray,
    angle_cmd: FloatArray,
    dt: float,
) -> None:  # pragma: no cover
    """Compiled :func:`actuator_step` for one airship, in place on ``thrust`` and ``angle``.

    Parameters
    ----------
    dyn : DynamicsPack
    thrust, angle : numpy.ndarray, shape (n_propellers,)
        States (N, rad), overwritten with the states after ``dt``.
    thrust_cmd, angle_cmd : numpy.ndarray, shape (n_propellers,)
        Commands (N, rad).
    dt : float
        Step, s.
    """
    for i in range(thrust.shape[0]):
        c = min(max(thrust_cmd[i], dyn.T_min[i]), dyn.T_max[i])
        T = lag_rate_step_scalar(thrust[i], c, dt, dyn.tau_T[i], dyn.rate[i])
        thrust[i] = min(max(T, dyn.T_min[i]), dyn.T_max[i])
        ca = min(max(angle_cmd[i], dyn.alpha_min[i]), dyn.alpha_max[i])
        a = lag_rate_step_scalar(angle[i], ca, dt, dyn.tau_alpha[i], dyn.slew[i])
        angle[i] = min(max(a, dyn.alpha_min[i]), dyn.alpha_max[i])
