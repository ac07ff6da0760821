"""The wind's lane functions: the turbulence samples, and the wind seen at a sample.

The spatially uniform part of the wind (mean, series, tides, gusts) is the same for every
run and is tabulated per batch at the RK4 stage times (``Signals.wind_tab``); the plant's
right-hand side reads it (:func:`stratoship.engine.lanes.derivative_lanes`). What is per run
lives here: the Dryden turbulence (:mod:`stratoship.wind.turbulence`), sampled every
``turb_every`` controller steps with the run's counter-based noise, and the log's wind and
airspeed at each sample.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.engine.layout import (
    AIRSPEED,
    FIELD,
    M_PEAK_AIRSPEED,
    M_TURB_SIGMA,
    M_WIND_MAX,
    M_WIND_MEAN,
    MET,
    REF,
    TURB_AT,
    TURB_NEXT,
    TURB_NOW,
    TURB_X,
    VANE,
    WIND_NOW,
    C,
    S,
    U,
    V,
)

__all__ = ["field_lanes", "vane_lanes", "vane_step", "wind_sample_lanes"]

FloatArray = npt.NDArray[np.float64]

_C_V1 = math.sqrt(3.0) / math.sqrt(2.0)  # v_g = sigma (_C_V1 x_1 + _C_V2 x_2)
_C_V2 = (1.0 - math.sqrt(3.0)) / math.sqrt(2.0)


@njit(cache=True, inline="always")
def _mix(z: np.uint64) -> np.uint64:
    """SplitMix64's output function."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def _uniform(key: np.uint64, position: int) -> float:
    """The uniform in (0, 1) at ``position`` of stream ``key`` (SplitMix64)."""
    h = _mix(key + np.uint64(position) * np.uint64(0x9E3779B97F4A7C15))
    return (np.float64(h >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16


@njit(cache=True, inline="always", error_model="numpy")
def _normals(key: np.uint64, j: int) -> tuple[float, float, float]:
    """Three of the four standard normals of sample ``j`` (two Box-Muller pairs)."""
    base = 4 * j + 1
    u0 = _uniform(key, base)
    u1 = _uniform(key, base + 1)
    u2 = _uniform(key, base + 2)
    u3 = _uniform(key, base + 3)
    r0 = math.sqrt(-2.0 * math.log(u0))
    r2 = math.sqrt(-2.0 * math.log(u2))
    a0 = 6.283185307179586 * u1
    a2 = 6.283185307179586 * u3
    return r0 * math.cos(a0), r0 * math.sin(a0), r2 * math.cos(a2)


@njit(cache=True, inline="always", error_model="numpy")
def _cell(q: float, q0: float, step: float, n: int) -> tuple[int, float, float]:
    """Cell ``i`` in ``[0, n - 2]``, fraction in [0, 1] and the 1/step a gradient takes
    (0 outside the grid, where the field is held at its edge)."""
    f = (q - q0) / step
    inside = 1.0 / step
    if not f > 0.0:  # below the grid, or NaN
        f = 0.0
        inside = 0.0
    elif f > n - 1:
        f = float(n - 1)
        inside = 0.0
    i = int(f)
    i = i if i < n - 1 else n - 2
    return i, f - i, inside


@njit(cache=True, inline="always", error_model="numpy")
def field_lanes(
    W: FloatArray,
    L: int,
    runs: npt.NDArray[np.int64],
    t: float,
    pos: int,
    src: int,
    w_x: float,
    w_y: float,
    fields: FloatArray,
    grid: FloatArray,
) -> None:
    """Each lane's wind field at its position ``W[pos], W[pos + 1]`` and time ``t``, into the
    ``field`` block: ``w_f``, its rate along the path ``dw_f/dt + (grad w_f) eta_dot`` and
    the air's acceleration ``dw_f/dt + (grad w_f) (w + w_f)`` (``w = (w_x, w_y)`` the
    uniform wind), with ``eta_dot = J(psi) [u, v]`` of the state at ``W[src ..]``.

    ``fields[run]`` (nx, ny, nt, 2) is the run's field on the uniform grid ``grid`` =
    (x0, dx, nx, y0, dy, ny, t0, dt, nt); trilinear in (x, y, t) and held at the grid's
    edge outside it (the gradient is then zero).
    """
    nx = int(grid[2])
    ny = int(grid[5])
    nt = int(grid[8])
    k, ft, inv_t = _cell(t, grid[6], grid[7], nt)
    for n in range(L):
        run = runs[n]
        i, fx, inv_x = _cell(W[pos * L + n], grid[0], grid[1], nx)
        j, fy, inv_y = _cell(W[(pos + 1) * L + n], grid[3], grid[4], ny)
        u = W[src * L + n]
        v = W[(src + 1) * L + n]
        c = W[(src + 3) * L + n]
        s = W[(src + 4) * L + n]
        x_dot = c * u - s * v
        y_dot = s * u + c * v
        v_x, t_x, dx_x, dy_x = _trilinear(fields, run, i, j, k, 0, fx, fy, ft)
        v_y, t_y, dx_y, dy_y = _trilinear(fields, run, i, j, k, 1, fx, fy, ft)
        t_x *= inv_t
        t_y *= inv_t
        dx_x *= inv_x
        dx_y *= inv_x
        dy_x *= inv_y
        dy_y *= inv_y
        a_x = w_x + v_x  # the air's velocity, which carries the field's pattern
        a_y = w_y + v_y
        W[FIELD * L + n] = v_x
        W[(FIELD + 1) * L + n] = v_y
        W[(FIELD + 2) * L + n] = t_x + dx_x * x_dot + dy_x * y_dot
        W[(FIELD + 3) * L + n] = t_y + dx_y * x_dot + dy_y * y_dot
        W[(FIELD + 4) * L + n] = t_x + dx_x * a_x + dy_x * a_y
        W[(FIELD + 5) * L + n] = t_y + dx_y * a_x + dy_y * a_y


@njit(cache=True, inline="always", error_model="numpy")
def _trilinear(
    fields: FloatArray, run: int, i: int, j: int, k: int, comp: int, fx: float, fy: float,
    ft: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Component ``comp`` of run ``run``'s field in cell (i, j, k) at fractions (fx, fy, ft):
    its value and its differences across the cell in t, x and y (per unit fraction)."""
    c000 = fields[run, i, j, k, comp]
    c100 = fields[run, i + 1, j, k, comp]
    c010 = fields[run, i, j + 1, k, comp]
    c110 = fields[run, i + 1, j + 1, k, comp]
    c001 = fields[run, i, j, k + 1, comp]
    c101 = fields[run, i + 1, j, k + 1, comp]
    c011 = fields[run, i, j + 1, k + 1, comp]
    c111 = fields[run, i + 1, j + 1, k + 1, comp]
    e00 = c000 + fx * (c100 - c000)  # along x at the four (y, t) edges, then y, then t
    e10 = c010 + fx * (c110 - c010)
    e01 = c001 + fx * (c101 - c001)
    e11 = c011 + fx * (c111 - c011)
    f0 = e00 + fy * (e10 - e00)
    f1 = e01 + fy * (e11 - e01)
    gx0 = (c100 - c000) + fy * ((c110 - c010) - (c100 - c000))
    gx1 = (c101 - c001) + fy * ((c111 - c011) - (c101 - c001))
    gy0 = e10 - e00
    gy1 = e11 - e01
    return f0 + ft * (f1 - f0), f1 - f0, gx0 + ft * (gx1 - gx0), gy0 + ft * (gy1 - gy0)


@njit(cache=True, inline="always", error_model="numpy")
def wind_sample_lanes(
    W: FloatArray,
    L: int,
    runs: npt.NDArray[np.int64],
    k: int,
    dt: float,
    n_steps: int,
    wind_on: bool,
    w_x: float,
    w_y: float,
    field_on: bool,
    turb_on: bool,
    turb_par: FloatArray,
    turb_every: int,
    wind_keys: npt.NDArray[np.uint64],
) -> None:
    """The wind at sample ``k`` for every lane; a new turbulence sample where one is due.

    ``(w_x, w_y)`` is the spatially uniform wind at ``t_k``. With turbulence, at
    ``k = j turb_every`` the sample ``j`` becomes the current one (at ``k = 0`` it is drawn
    from the filters' stationary law) and sample ``j + 1`` is drawn over the interval at
    the air-relative speed of ``t_k`` (floored at ``V_min``), exactly
    (:func:`stratoship.wind.turbulence.transition`). Then the log's wind
    ``w + R(psi) g`` and airspeed ``|nu - nu_w|`` and the wind metrics.
    """
    if turb_on and k % turb_every == 0:
        sigma = turb_par[0]
        interval = turb_every * dt
        j = k // turb_every
        for n in range(L):
            key = wind_keys[runs[n]]
            if k == 0:
                z0, z1, z2 = _normals(key, 0)
                W[TURB_X * L + n] = z0
                W[(TURB_X + 1) * L + n] = z1
                W[(TURB_X + 2) * L + n] = 0.5 * z1 + 0.5 * z2
                x1 = W[(TURB_X + 1) * L + n]
                x2 = W[(TURB_X + 2) * L + n]
                W[TURB_NOW * L + n] = sigma * W[TURB_X * L + n]
                W[(TURB_NOW + 1) * L + n] = sigma * (_C_V1 * x1 + _C_V2 * x2)
            else:
                W[TURB_NOW * L + n] = W[TURB_NEXT * L + n]
                W[(TURB_NOW + 1) * L + n] = W[(TURB_NEXT + 1) * L + n]
            c = W[C * L + n]
            s = W[S * L + n]
            wx_n = w_x + W[FIELD * L + n] if field_on else w_x
            wy_n = w_y + W[(FIELD + 1) * L + n] if field_on else w_y
            u_r = W[U * L + n] - (c * wx_n + s * wy_n) - W[TURB_NOW * L + n]
            v_r = W[V * L + n] - (-s * wx_n + c * wy_n) - W[(TURB_NOW + 1) * L + n]
            speed = math.sqrt(u_r * u_r + v_r * v_r)
            speed = speed if speed > turb_par[2] else turb_par[2]
            delta = speed * interval / turb_par[1]
            a = math.exp(-delta)
            q11 = -math.expm1(-2.0 * delta)
            a2 = a * a
            q12 = 0.5 * q11 - a2 * delta
            q22 = 0.5 * q11 - a2 * delta * (delta + 1.0)
            l11 = math.sqrt(q11)
            l21 = q12 / l11
            rest = q22 - l21 * l21
            l22 = math.sqrt(rest) if rest > 0.0 else 0.0
            z0, z1, z2 = _normals(key, j + 1)
            x_u = W[TURB_X * L + n]
            x1 = W[(TURB_X + 1) * L + n]
            x2 = W[(TURB_X + 2) * L + n]
            x_u = a * x_u + l11 * z0
            x2 = delta * a * x1 + a * x2 + l21 * z1 + l22 * z2
            x1 = a * x1 + l11 * z1
            W[TURB_X * L + n] = x_u
            W[(TURB_X + 1) * L + n] = x1
            W[(TURB_X + 2) * L + n] = x2
            W[TURB_NEXT * L + n] = sigma * x_u
            W[(TURB_NEXT + 1) * L + n] = sigma * (_C_V1 * x1 + _C_V2 * x2)
    if not wind_on:
        for n in range(L):
            u = W[U * L + n]
            v = W[V * L + n]
            airspeed = math.sqrt(u * u + v * v)
            W[AIRSPEED * L + n] = airspeed
            peak = W[(MET + M_PEAK_AIRSPEED) * L + n]
            W[(MET + M_PEAK_AIRSPEED) * L + n] = airspeed if airspeed > peak else peak
        return
    theta = (k % turb_every) / turb_every if turb_on else 0.0
    for n in range(L):
        c = W[C * L + n]
        s = W[S * L + n]
        wx_n = w_x + W[FIELD * L + n] if field_on else w_x
        wy_n = w_y + W[(FIELD + 1) * L + n] if field_on else w_y
        g_u0 = W[TURB_NOW * L + n]
        g_v0 = W[(TURB_NOW + 1) * L + n]
        g_u = g_u0 + theta * (W[TURB_NEXT * L + n] - g_u0)
        g_v = g_v0 + theta * (W[(TURB_NEXT + 1) * L + n] - g_v0)
        wx = wx_n + (c * g_u - s * g_v)
        wy = wy_n + (s * g_u + c * g_v)
        W[WIND_NOW * L + n] = wx
        W[TURB_AT * L + n] = g_u
        W[(TURB_AT + 1) * L + n] = g_v
        W[(WIND_NOW + 1) * L + n] = wy
        u_r = W[U * L + n] - (c * wx_n + s * wy_n) - g_u
        v_r = W[V * L + n] - (-s * wx_n + c * wy_n) - g_v
        airspeed = math.sqrt(u_r * u_r + v_r * v_r)
        W[AIRSPEED * L + n] = airspeed
        peak = W[(MET + M_PEAK_AIRSPEED) * L + n]
        W[(MET + M_PEAK_AIRSPEED) * L + n] = airspeed if airspeed > peak else peak
        speed = math.sqrt(wx * wx + wy * wy)
        peak = W[(MET + M_WIND_MAX) * L + n]
        W[(MET + M_WIND_MAX) * L + n] = speed if speed > peak else peak
        if k < n_steps:
            W[(MET + M_WIND_MEAN) * L + n] += speed * dt
            W[(MET + M_TURB_SIGMA) * L + n] += 0.5 * (g_u * g_u + g_v * g_v) * dt


@njit(cache=True, inline="always", error_model="numpy")
def vane_lanes(W: FloatArray, L: int, k: int, gain: float, w_min: float) -> None:
    """A weathervaning watch circle at sample ``k``, after the wind at the sample: every
    lane's heading for the next sample (:class:`stratoship.guidance.WatchCircle`).

    The wind measured at the airship (``WIND_NOW``) is low-passed,
    ``w_f <- w_f + gain (w - w_f)`` (``w_f = w`` at ``k = 0``), and the reference heading
    becomes ``atan2(-w_f,y, -w_f,x)``, the nose into it, unless ``|w_f| < w_min`` (m/s),
    where the heading is held.
    """
    for n in range(L):
        w_x = W[WIND_NOW * L + n]
        w_y = W[(WIND_NOW + 1) * L + n]
        if k == 0:
            f_x = w_x
            f_y = w_y
        else:
            f_x = W[VANE * L + n]
            f_y = W[(VANE + 1) * L + n]
            f_x += gain * (w_x - f_x)
            f_y += gain * (w_y - f_y)
        W[VANE * L + n] = f_x
        W[(VANE + 1) * L + n] = f_y
        if f_x * f_x + f_y * f_y >= w_min * w_min:
            W[(REF + 2) * L + n] = math.atan2(-f_y, -f_x)


@njit(cache=True, error_model="numpy")
def vane_step(
    W: FloatArray, k: int, w_x: float, w_y: float, gain: float, w_min: float
) -> None:  # pragma: no cover  (compiled; tests/test_guidance.py checks it against a batch)
    """:func:`vane_lanes` for one controller (:class:`stratoship.Stepper`), the wind
    ``(w_x, w_y)`` (m/s, earth frame) measured at its sample ``k``."""
    W[WIND_NOW] = w_x
    W[WIND_NOW + 1] = w_y
    vane_lanes(W, 1, k, gain, w_min)
