"""The compiled closed loop: RK4 plant, sampled-and-held controller, one run or a batch.

One kernel runs everything. :func:`run_batch` simulates N runs (one airship each: its own
parameters, initial state and target) with ``numba.prange``; a single run is a batch of
one. Per run and per controller sample ``t_k = k dt``, k = 0..n:

1. the controller reads the exact state (eta, nu), computes its sliding variable s, its
   acceleration command a and the body force tau (mapped through its nominal model), and
   tau is clipped to the actuator limits (the place where allocation will sit);
2. the row of logged signals and the online metrics are updated;
3. if k < n, the plant (1)-(2) is integrated over [t_k, t_k + dt] by ``substeps`` classic
   RK4 steps with tau held (zero-order hold); the disturbance is evaluated at the stage times.

A run whose state becomes non-finite, or exceeds the divergence limits, stops with a status
and leaves NaN in the rest of its rows; the other runs are unaffected.

Speed: tau_d(t) is the same for every run, so it is tabulated once per batch at the RK4
stage times; the per-run loop is compiled with floating-point contraction (fused
multiply-add) allowed, which changes results by rounding only (one rounding fewer per
``a * b + c``) and never reorders sums. NaN and infinity keep their IEEE meaning. The
heading's cos/sin are computed once per run and then carried from step to step by the RK4's
own small-angle rotation (renormalised), so the loop calls no cos/sin; docs/model.md has the
rest of the speed notes (the fuzzy basis, the branch-free sign).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from stratoship.control.base import (
    KIND_FLS_FTSMC,
    KIND_NONE,
    KIND_NTSMC,
    KIND_SMC,
    MAP_IDENTITY,
    MAP_MODEL,
    N_FLS_INPUTS,
    Controller,
)
from stratoship.control.fls_ftsmc import N_MERGED_INPUTS, merged_logit_table
from stratoship.control.fuzzy import adapt, fls_basis, fls_output, kernel_tables
from stratoship.control.ntsmc import ntsmc_axis
from stratoship.control.smc import smc_axis
from stratoship.disturbances import Disturbance
from stratoship.model.aero import AeroModel
from stratoship.model.airship import mass_matrix_inverse, n_vector, nu_dot
from stratoship.model.kinematics import (
    body_to_earth,
    earth_to_body,
    j_dot_nu,
    rotate_small,
    wrap_angle,
)
from stratoship.params import PARAM_NAMES, AirshipParams

__all__ = [
    "CHANNELS",
    "METRIC_NAMES",
    "BatchArrays",
    "Limits",
    "MetricsOnly",
    "SavePolicy",
    "Status",
    "Tolerances",
    "Trajectories",
    "run_batch",
]

FloatArray = npt.NDArray[np.float64]


class Status(IntEnum):
    """How a run ended."""

    OK = 0
    DIVERGED = 1
    NON_FINITE = 2

    @property
    def label(self) -> str:
        """The status as tables and files write it: ``ok``, ``diverged``, ``non_finite``."""
        return self.name.lower()

    @property
    def message(self) -> str:
        """What the status means and what to try."""
        return {
            Status.OK: "completed the horizon",
            Status.DIVERGED: (
                "stopped: speed or yaw rate exceeded the divergence limits "
                "(simulation.max_speed / max_yaw_rate); lower the gains or add actuator limits"
            ),
            Status.NON_FINITE: (
                "stopped: the state became NaN or infinite; reduce simulation.dt or check "
                "the parameters"
            ),
        }[self]


#: Logged signals, one column each, in this order (SI units; e is eta - eta_d, psi wrapped).
CHANNELS: Final[tuple[str, ...]] = (
    "x", "y", "psi", "u", "v", "r",
    "tau_u", "tau_v", "tau_r",
    "a_x", "a_y", "a_psi",
    "s_x", "s_y", "s_psi",
    "V",
    "f_hat_x", "f_hat_y", "f_hat_psi",
    "f_x", "f_y", "f_psi",
    "e_x", "e_y", "e_psi",
)  # fmt: skip

#: Online metrics written by the kernel, in this order (see :mod:`stratoship.metrics`).
METRIC_NAMES: Final[tuple[str, ...]] = (
    "settling_time",
    "reach_time_x", "reach_time_y", "reach_time_psi",
    "e_reach_x", "e_reach_y", "e_reach_psi",
    "zero_time_x", "zero_time_y", "zero_time_psi",
    "iae_x", "iae_y", "iae_psi",
    "ise_x", "ise_y", "ise_psi",
    "itae_x", "itae_y", "itae_psi",
    "effort_u", "effort_v", "effort_r",
    "chatter_a_x", "chatter_a_y", "chatter_a_psi",
    "chatter_tau_u", "chatter_tau_v", "chatter_tau_r",
    "peak_speed", "peak_tau_u", "peak_tau_v", "peak_tau_r",
    "final_e_x", "final_e_y", "final_e_psi",
)  # fmt: skip

_N_CH: Final = len(CHANNELS)
_N_MET: Final = len(METRIC_NAMES)
# Metric offsets used by the kernel.
_M_SETTLE: Final = 0
_M_REACH: Final = 1
_M_EREACH: Final = 4
_M_ZERO: Final = 7
_M_IAE: Final = 10
_M_ISE: Final = 13
_M_ITAE: Final = 16
_M_EFFORT: Final = 19
_M_TV_A: Final = 22
_M_TV_TAU: Final = 25
_M_PEAK_SPEED: Final = 28
_M_PEAK_TAU: Final = 29
_M_FINAL: Final = 32


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Error tolerances of the settling and zero-error metrics.

    Parameters
    ----------
    position : float
        Position error norm ``hypot(x_e, y_e)`` that counts as settled, m (> 0). Default 1 m.
    yaw : float
        ``|psi_e|`` that counts as settled, rad (> 0). Default 0.01 rad.
    """

    position: float = 1.0
    yaw: float = 0.01

    def __post_init__(self) -> None:
        for name in ("position", "yaw"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"metrics.{name}_tol must be finite and > 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class Limits:
    """Actuator limits and divergence thresholds.

    Parameters
    ----------
    tau_max : tuple of 3 floats
        Symmetric limits on tau_u (N), tau_v (N), tau_r (N m); ``inf`` = unlimited (paper).
    max_speed : float
        A run whose ground speed exceeds this (m/s) is stopped as diverged.
    max_yaw_rate : float
        A run whose ``|r|`` exceeds this (rad/s) is stopped as diverged.
    """

    tau_max: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    max_speed: float = 1000.0
    max_yaw_rate: float = 10.0

    def __post_init__(self) -> None:
        if len(self.tau_max) != 3 or not all(v > 0.0 for v in self.tau_max):
            raise ValueError(f"actuators.tau_max must be 3 values > 0, got {list(self.tau_max)}")
        for name in ("max_speed", "max_yaw_rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"simulation.{name} must be finite and > 0, got {value!r}")


class SavePolicy:
    """What a run keeps: full or decimated trajectories, or metrics only."""

    every: int = 0


@dataclass(frozen=True, slots=True)
class Trajectories(SavePolicy):
    """Keep every ``every``-th controller sample of every logged signal (1 = all)."""

    every: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 1:
            raise ValueError(f"save.every must be an integer >= 1, got {self.every!r}")


@dataclass(frozen=True, slots=True)
class MetricsOnly(SavePolicy):
    """Keep the online metrics only (memory independent of the horizon)."""

    every: int = 0


@dataclass(frozen=True, slots=True)
class BatchArrays:
    """Raw output of :func:`run_batch`.

    Attributes
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Times of the kept rows, s.
    trajectories : numpy.ndarray, shape (n_runs, n_rows, len(CHANNELS))
        Logged signals (``n_rows = 0`` under :class:`MetricsOnly`); NaN after a failure.
    metrics : numpy.ndarray, shape (n_runs, len(METRIC_NAMES))
    status : numpy.ndarray of int8, shape (n_runs,)
    steps : numpy.ndarray of int64, shape (n_runs,)
        Plant steps completed (``n_steps`` for a run that finished).
    """

    t: FloatArray
    trajectories: FloatArray
    metrics: FloatArray
    status: npt.NDArray[np.int8]
    steps: npt.NDArray[np.int64]


# --------------------------------------------------------------------------- kernel


@njit(cache=True, inline="always")
def _plant_derivative(
    c: float,
    s: float,
    u: float,
    v: float,
    r: float,
    f_u: float,
    f_v: float,
    f_r: float,
    p: FloatArray,
    Minv: FloatArray,
    K23: float,
    rho: float,
    wind_x: float,
    wind_y: float,
    aero_kind: int,
    aero_c: FloatArray,
    aero_table: FloatArray,
) -> tuple[float, float, float, float, float, float]:
    """Right-hand side of (1)-(2): ``(x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot)``.

    ``c, s`` are cos/sin of the heading; ``f_*`` the total force ``tau + tau_d``.
    """
    u_w, v_w = earth_to_body(c, s, wind_x, wind_y)
    ud, vd, rd = nu_dot(p, Minv, K23, rho, aero_kind, aero_c, aero_table, u, v, r, u_w, v_w,
                        f_u, f_v, f_r)  # fmt: skip
    return c * u - s * v, s * u + c * v, r, ud, vd, rd


def _disturbance_table(
    disturbance: Disturbance, dt: float, n_steps: int, substeps: int
) -> FloatArray:
    """tau_d at every RK4 stage time of the horizon, shape (2 n_steps substeps + 1, 3).

    Row ``2 g`` is the start of RK4 step ``g = k substeps + sub``, row ``2 g + 1`` its
    midpoint and row ``2 g + 2`` its end (the next step's start); the times are formed as
    the kernel forms them (``k dt + sub h``, ``+ h / 2``, ``+ h``). The disturbance is the
    same for every run of a batch, so it is evaluated once per batch (vectorised), not once
    per run and stage.
    """
    h = dt / substeps
    ts = (np.arange(n_steps, dtype=np.float64)[:, None] * dt
          + np.arange(substeps, dtype=np.float64)[None, :] * h).ravel()  # fmt: skip
    times = np.empty(2 * n_steps * substeps + 1)
    times[0] = 0.0
    times[1::2] = ts + 0.5 * h
    times[2::2] = ts + h
    return np.ascontiguousarray(disturbance.force(times))


@njit(cache=True, fastmath={"contract"})
def _run(
    state: FloatArray,
    eta_d: FloatArray,
    p: FloatArray,
    p_hat: FloatArray,
    rho: float,
    wind: FloatArray,
    aero_kind: int,
    aero_c: FloatArray,
    aero_table: FloatArray,
    dist_tab: FloatArray,
    kind: int,
    gains: FloatArray,
    centres: FloatArray,
    inv_width: FloatArray,
    in_scale: FloatArray,
    theta: FloatArray,
    dt: float,
    n_steps: int,
    substeps: int,
    tau_max: FloatArray,
    max_speed: float,
    max_yaw_rate: float,
    pos_tol: float,
    yaw_tol: float,
    every: int,
    traj: FloatArray,
    met: FloatArray,
) -> tuple[int, int]:
    """Simulate one run in place; return ``(status, steps completed)``."""
    Minv = mass_matrix_inverse(p)
    M_hat = np.linalg.inv(mass_matrix_inverse(p_hat)) if kind != KIND_NONE else np.eye(3)
    mapping = int(gains[16])
    p_int = int(gains[9])
    q_int = int(gains[10])
    gamma_W = gains[14]
    beta_W = gains[15]
    wind_x = wind[0]
    wind_y = wind[1]
    n_rules = theta.shape[1]
    xi = np.zeros(n_rules)
    logits = np.zeros(n_rules)
    z = np.zeros(N_FLS_INPUTS)
    # equal widths (the affine form): the 15 inputs merge into 10, one table per run
    merged = kind == KIND_FLS_FTSMC and inv_width.shape[1] == 0
    table = np.zeros((n_rules, N_MERGED_INPUTS + 1))
    w_in = np.zeros(N_MERGED_INPUTS)
    if merged:
        merged_logit_table(centres, in_scale, eta_d, table)
    tol = np.array([pos_tol, pos_tol, yaw_tol])

    K23 = p[8] ** (2.0 / 3.0)
    K23_hat = p_hat[8] ** (2.0 / 3.0)
    x, y, psi, u, v, r = state[0], state[1], state[2], state[3], state[4], state[5]
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    h = dt / substeps
    inv_dt = 1.0 / dt
    d_u0, d_v0, d_r0 = dist_tab[0, 0], dist_tab[0, 1], dist_tab[0, 2]
    for j in range(_N_MET):
        met[j] = 0.0
    for j in range(3):
        met[_M_REACH + j] = np.nan
        met[_M_EREACH + j] = np.nan
        met[_M_ZERO + j] = np.nan
    s_sign0 = np.zeros(3)
    e = np.zeros(3)
    ed = np.zeros(3)
    ed_prev = np.zeros(3)
    a = np.zeros(3)
    a_prev = np.zeros(3)
    s_v = np.zeros(3)
    tau = np.zeros(3)
    tau_prev = np.zeros(3)
    fh = np.zeros(3)
    last_violation = -1
    status = 0
    k_end = n_steps
    row_i = 0
    next_row_k = 0 if every > 0 else -1  # a counter, not k % every (an integer division)

    for k in range(n_steps + 1):
        t = k * dt
        # ---- controller: errors, sliding variable, acceleration command, force
        e[0] = x - eta_d[0]
        e[1] = y - eta_d[1]
        e[2] = wrap_angle(psi - eta_d[2])
        ed[0], ed[1] = body_to_earth(cpsi, spsi, u, v)
        ed[2] = r
        jd_x, jd_y = j_dot_nu(cpsi, spsi, u, v, r)
        fh[0] = 0.0
        fh[1] = 0.0
        fh[2] = 0.0
        if kind == KIND_SMC:
            for i in range(3):
                a[i], s_v[i] = smc_axis(e[i], ed[i], gains[i], gains[3 + i], gains[6 + i],
                                        gains[11 + i])  # fmt: skip
        elif kind in (KIND_NTSMC, KIND_FLS_FTSMC):
            for i in range(3):
                a[i], s_v[i] = ntsmc_axis(e[i], ed[i], gains[i], gains[3 + i], p_int, q_int,
                                          gains[11 + i])  # fmt: skip
            if kind == KIND_FLS_FTSMC:
                if merged:  # w = [x, y, e_psi, psi, eta_dot, eta_ddot] (merged_logit_table)
                    w_in[0] = x
                    w_in[1] = y
                    w_in[2] = e[2]
                    w_in[3] = psi
                    for i in range(3):
                        w_in[4 + i] = ed[i]
                        # eta_ddot by backward difference of the measured eta_dot
                        w_in[7 + i] = (ed[i] - ed_prev[i]) * inv_dt if k > 0 else 0.0
                    fls_basis(w_in, table, inv_width, logits, xi)
                else:  # the paper's x = [e, e_dot, eta, eta_dot, eta_ddot], scaled
                    for i in range(3):
                        z[i] = e[i] * in_scale[i]
                        z[3 + i] = ed[i] * in_scale[3 + i]
                        z[9 + i] = ed[i] * in_scale[9 + i]
                        edd = (ed[i] - ed_prev[i]) * inv_dt if k > 0 else 0.0
                        z[12 + i] = edd * in_scale[12 + i]
                    z[6] = x * in_scale[6]
                    z[7] = y * in_scale[7]
                    z[8] = psi * in_scale[8]
                    fls_basis(z, centres, inv_width, logits, xi)
                fh[0], fh[1], fh[2] = fls_output(theta, xi)
                for i in range(3):
                    a[i] -= fh[i]
        else:
            for i in range(3):
                a[i] = 0.0
                s_v[i] = 0.0
        if kind == KIND_NONE:
            tau[0] = 0.0
            tau[1] = 0.0
            tau[2] = 0.0
        else:
            # tau = M_bar J^T (a - J_dot nu) [+ N_hat(nu)]
            b_u, b_v = earth_to_body(cpsi, spsi, a[0] - jd_x, a[1] - jd_y)
            b_r = a[2]
            if mapping == MAP_IDENTITY:
                tau[0], tau[1], tau[2] = b_u, b_v, b_r
            else:
                for i in range(3):
                    tau[i] = M_hat[i, 0] * b_u + M_hat[i, 1] * b_v + M_hat[i, 2] * b_r
                if mapping == MAP_MODEL:
                    # the controller's model: nominal parameters, no knowledge of the wind
                    N_u, N_v, N_r = n_vector(p_hat, K23_hat, rho, aero_kind, aero_c, aero_table,
                                             u, v, r, 0.0, 0.0)  # fmt: skip
                    tau[0] += N_u
                    tau[1] += N_v
                    tau[2] += N_r
            for i in range(3):
                if tau[i] > tau_max[i]:
                    tau[i] = tau_max[i]
                elif tau[i] < -tau_max[i]:
                    tau[i] = -tau_max[i]
        if kind == KIND_FLS_FTSMC:
            adapt(theta, xi, s_v[0], s_v[1], s_v[2], gamma_W, beta_W, dt)

        # ---- first RK4 stage, shared with the log of the true f = eta_ddot - a
        k1 = _plant_derivative(cpsi, spsi, u, v, r, tau[0] + d_u0, tau[1] + d_v0, tau[2] + d_r0,
                               p, Minv, K23, rho, wind_x, wind_y, aero_kind, aero_c,
                               aero_table)  # fmt: skip

        # ---- online metrics
        speed = math.sqrt(u * u + v * v)
        if math.sqrt(e[0] * e[0] + e[1] * e[1]) > pos_tol or abs(e[2]) > yaw_tol:
            last_violation = k
        for i in range(3):
            si = s_v[i]
            if k == 0:
                s_sign0[i] = 1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0)
            if math.isnan(met[_M_REACH + i]):
                sgn = 1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0)
                if sgn == 0.0 or sgn != s_sign0[i]:
                    met[_M_REACH + i] = t
                    met[_M_EREACH + i] = abs(e[i])
            reached = not math.isnan(met[_M_REACH + i])
            if reached and math.isnan(met[_M_ZERO + i]) and abs(e[i]) <= tol[i]:
                met[_M_ZERO + i] = t
            ae = abs(e[i])
            if k < n_steps:
                met[_M_IAE + i] += ae * dt
                met[_M_ISE + i] += ae * ae * dt
                met[_M_ITAE + i] += t * ae * dt
                met[_M_EFFORT + i] += abs(tau[i]) * dt
            if k > 0:
                met[_M_TV_A + i] += abs(a[i] - a_prev[i])
                met[_M_TV_TAU + i] += abs(tau[i] - tau_prev[i])
            if abs(tau[i]) > met[_M_PEAK_TAU + i]:
                met[_M_PEAK_TAU + i] = abs(tau[i])
            met[_M_FINAL + i] = e[i]
            a_prev[i] = a[i]
            tau_prev[i] = tau[i]
            ed_prev[i] = ed[i]
        if speed > met[_M_PEAK_SPEED]:
            met[_M_PEAK_SPEED] = speed

        # ---- log
        if k == next_row_k:  # every > 0: the kept samples k = 0, every, 2 every, ...
            row = traj[row_i]
            row_i += 1
            next_row_k += every
            row[0] = x
            row[1] = y
            row[2] = psi
            row[3] = u
            row[4] = v
            row[5] = r
            for i in range(3):
                row[6 + i] = tau[i]
                row[9 + i] = a[i]
                row[12 + i] = s_v[i]
                row[16 + i] = fh[i]
                row[22 + i] = e[i]
            row[15] = 0.5 * (s_v[0] * s_v[0] + s_v[1] * s_v[1] + s_v[2] * s_v[2])
            eta_dd_x = jd_x + cpsi * k1[3] - spsi * k1[4]
            eta_dd_y = jd_y + spsi * k1[3] + cpsi * k1[4]
            row[19] = eta_dd_x - a[0]
            row[20] = eta_dd_y - a[1]
            row[21] = k1[5] - a[2]

        if k == n_steps:
            break

        # ---- plant: RK4 over [t, t + dt] with tau held; tau_d at the stage times
        for sub in range(substeps):
            hh = 0.5 * h
            g = 2 * (k * substeps + sub)
            d_um, d_vm, d_rm = dist_tab[g + 1, 0], dist_tab[g + 1, 1], dist_tab[g + 1, 2]
            d_u1, d_v1, d_r1 = dist_tab[g + 2, 0], dist_tab[g + 2, 1], dist_tab[g + 2, 2]
            if sub == 0:
                d1 = k1
            else:
                d1 = _plant_derivative(cpsi, spsi, u, v, r, tau[0] + d_u0, tau[1] + d_v0,
                                       tau[2] + d_r0, p, Minv, K23, rho, wind_x, wind_y,
                                       aero_kind, aero_c, aero_table)  # fmt: skip
            c2, s2 = rotate_small(cpsi, spsi, hh * d1[2])
            d2 = _plant_derivative(c2, s2, u + hh * d1[3], v + hh * d1[4], r + hh * d1[5],
                                   tau[0] + d_um, tau[1] + d_vm, tau[2] + d_rm, p, Minv, K23,
                                   rho, wind_x, wind_y, aero_kind, aero_c, aero_table)  # fmt: skip
            c3, s3 = rotate_small(cpsi, spsi, hh * d2[2])
            d3 = _plant_derivative(c3, s3, u + hh * d2[3], v + hh * d2[4], r + hh * d2[5],
                                   tau[0] + d_um, tau[1] + d_vm, tau[2] + d_rm, p, Minv, K23,
                                   rho, wind_x, wind_y, aero_kind, aero_c, aero_table)  # fmt: skip
            c4, s4 = rotate_small(cpsi, spsi, h * d3[2])
            d4 = _plant_derivative(c4, s4, u + h * d3[3], v + h * d3[4], r + h * d3[5],
                                   tau[0] + d_u1, tau[1] + d_v1, tau[2] + d_r1, p, Minv, K23,
                                   rho, wind_x, wind_y, aero_kind, aero_c, aero_table)  # fmt: skip
            w = h / 6.0
            x += w * (d1[0] + 2.0 * d2[0] + 2.0 * d3[0] + d4[0])
            y += w * (d1[1] + 2.0 * d2[1] + 2.0 * d3[1] + d4[1])
            dpsi = w * (d1[2] + 2.0 * d2[2] + 2.0 * d3[2] + d4[2])
            psi += dpsi
            cpsi, spsi = rotate_small(cpsi, spsi, dpsi)
            # one Newton step on 1/|(c, s)| keeps the pair on the unit circle
            norm = 1.5 - 0.5 * (cpsi * cpsi + spsi * spsi)
            cpsi *= norm
            spsi *= norm
            u += w * (d1[3] + 2.0 * d2[3] + 2.0 * d3[3] + d4[3])
            v += w * (d1[4] + 2.0 * d2[4] + 2.0 * d3[4] + d4[4])
            r += w * (d1[5] + 2.0 * d2[5] + 2.0 * d3[5] + d4[5])
            d_u0, d_v0, d_r0 = d_u1, d_v1, d_r1
        finite = (
            math.isfinite(x) and math.isfinite(y) and math.isfinite(psi)
            and math.isfinite(u) and math.isfinite(v) and math.isfinite(r)
        )  # fmt: skip
        if not finite:
            status = 2
        elif math.sqrt(u * u + v * v) > max_speed or abs(r) > max_yaw_rate:
            status = 1
        if status != 0:
            k_end = k + 1
            break

    if status != 0:
        first = -(-k_end // every) if every > 0 else 0  # first row not reached: ceil
        for row_i in range(first, traj.shape[0]):
            for c in range(traj.shape[1]):
                traj[row_i, c] = np.nan
        met[_M_SETTLE] = np.nan
        t_run = (k_end - 1) * dt
        for i in range(3):
            met[_M_TV_A + i] = met[_M_TV_A + i] / t_run if t_run > 0.0 else np.nan
            met[_M_TV_TAU + i] = met[_M_TV_TAU + i] / t_run if t_run > 0.0 else np.nan
        return status, k_end - 1
    t_end = n_steps * dt
    if last_violation < 0:
        met[_M_SETTLE] = 0.0
    elif last_violation < n_steps:
        met[_M_SETTLE] = (last_violation + 1) * dt
    else:
        met[_M_SETTLE] = np.nan
    for i in range(3):
        met[_M_TV_A + i] /= t_end
        met[_M_TV_TAU + i] /= t_end
    return status, n_steps


#: The read-only inputs shared by every run of a batch, packed as one tuple for the kernels:
#: ``(p_hat, rho, wind, aero_kind, aero_c, aero_table, dist_tab, kind, gains, centres,
#: inv_width, in_scale, theta0, dt, n_steps, substeps, tau_max, max_speed, max_yaw_rate,
#: pos_tol, yaw_tol, every)`` (see :func:`_run`; ``theta0`` of shape (n_rules, 3)).
BatchInputs = tuple[Any, ...]


@njit(cache=True, inline="always")
def _run_member(
    n: int,
    x0: FloatArray,
    eta_d: FloatArray,
    plant: FloatArray,
    shared: BatchInputs,
    traj: FloatArray,
    met: FloatArray,
) -> tuple[int, int]:
    """Run member ``n`` of a batch (its own copy of the FLS weights)."""
    (p_hat, rho, wind, aero_kind, aero_c, aero_table, dist_tab, kind, gains, centres,
     inv_width, in_scale, theta0, dt, n_steps, substeps, tau_max, max_speed, max_yaw_rate,
     pos_tol, yaw_tol, every) = shared  # fmt: skip
    theta = np.ascontiguousarray(theta0.T)
    return _run(
        x0[n], eta_d[n], plant[n], p_hat, rho, wind, aero_kind, aero_c, aero_table, dist_tab,
        kind, gains, centres, inv_width, in_scale, theta, dt, n_steps, substeps, tau_max,
        max_speed, max_yaw_rate, pos_tol, yaw_tol, every, traj[n], met[n],
    )  # fmt: skip


@njit(cache=True, parallel=True)
def _batch_kernel(
    x0: FloatArray,
    eta_d: FloatArray,
    plant: FloatArray,
    shared: BatchInputs,
    traj: FloatArray,
    met: FloatArray,
    status: npt.NDArray[np.int8],
    steps: npt.NDArray[np.int64],
) -> None:
    """Simulate every run of a batch, spread over the cores with ``prange``."""
    for n in prange(x0.shape[0]):
        status[n], steps[n] = _run_member(n, x0, eta_d, plant, shared, traj, met)


@njit(cache=True, nogil=True)
def _batch_kernel_serial(
    x0: FloatArray,
    eta_d: FloatArray,
    plant: FloatArray,
    shared: BatchInputs,
    traj: FloatArray,
    met: FloatArray,
    status: npt.NDArray[np.int8],
    steps: npt.NDArray[np.int64],
) -> None:
    """:func:`_batch_kernel` on one thread, without the GIL (for threaded task runners)."""
    for n in range(x0.shape[0]):
        status[n], steps[n] = _run_member(n, x0, eta_d, plant, shared, traj, met)


def _plausible_plants(p: FloatArray) -> npt.NDArray[np.bool_]:
    """Vectorised :class:`AirshipParams` validity per row (bounds, M positive definite)."""
    m, m_u, m_v, I_z, I_r, x_G, y_G, _, K = p.T
    A = m + m_u
    D = m + m_v
    det = A * (D * (I_z + I_r) - (m * x_G) ** 2) - (m * y_G) ** 2 * D
    ok: npt.NDArray[np.bool_] = (
        np.all(np.isfinite(p), axis=1) & (m > 0.0) & (I_z > 0.0) & (K > 0.0)
        & (m_u >= 0.0) & (m_v >= 0.0) & (I_r >= 0.0) & (det > 0.0)
    )  # fmt: skip
    return ok


def _as_rows(name: str, value: npt.ArrayLike, n_runs: int, width: int) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1:
        arr = np.broadcast_to(arr, (n_runs, arr.shape[0]))
    if arr.shape != (n_runs, width):
        raise ValueError(
            f"{name} must have shape ({width},) or ({n_runs}, {width}), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist() if arr.size <= 12 else '...'}")
    # always a fresh, writable C array: a read-only broadcast view (what one run's rows
    # would be) is another numba type, so another compiled kernel, whose rounding may differ
    return np.array(arr, dtype=np.float64, order="C", copy=True)


def run_batch(
    *,
    plant: Sequence[AirshipParams] | npt.ArrayLike,
    nominal: AirshipParams,
    controller: Controller,
    aero: AeroModel,
    disturbance: Disturbance,
    eta0: npt.ArrayLike,
    nu0: npt.ArrayLike,
    eta_d: npt.ArrayLike,
    rho: float,
    duration: float,
    dt: float = 0.01,
    substeps: int = 1,
    wind: tuple[float, float] = (0.0, 0.0),
    limits: Limits | None = None,
    tolerances: Tolerances | None = None,
    save: SavePolicy | None = None,
    parallel: bool = True,
) -> BatchArrays:
    """Simulate a batch of closed-loop runs in the compiled kernel.

    Parameters
    ----------
    plant : sequence of AirshipParams, or array_like of shape (n_runs, 9)
        The true airship of each run.
    nominal : AirshipParams
        The controller's nominal model (M_hat, N_hat).
    controller : Controller
        The control law (shared by all runs; FLS weights start from the law's initial Theta).
    aero : AeroModel
        Aerodynamic coefficients (plant and controller model).
    disturbance : Disturbance
        tau_d(t).
    eta0, nu0, eta_d : array_like, shape (3,) or (n_runs, 3)
        Initial pose (m, m, rad), initial body velocity (m/s, m/s, rad/s), target pose.
    rho : float
        Air density, kg/m^3.
    duration : float
        Horizon, s.
    dt : float
        Controller sample time and plant step, s (> 0).
    substeps : int
        RK4 steps per controller sample (>= 1).
    wind : tuple of 2 floats
        Constant earth-frame wind (x, y), m/s.
    limits : Limits, optional
        Actuator limits and divergence thresholds.
    tolerances : Tolerances, optional
        Settling tolerances.
    save : SavePolicy, optional
        :class:`Trajectories` (default, every sample) or :class:`MetricsOnly`.
    parallel : bool
        Spread the runs over all cores (default); ``False`` runs them on the calling thread
        with the GIL released (for task runners such as Dask that own the cores). The
        results are the same bit for bit.

    Returns
    -------
    BatchArrays
    """
    limits = Limits() if limits is None else limits
    tolerances = Tolerances() if tolerances is None else tolerances
    save = Trajectories() if save is None else save
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"simulation.dt must be finite and > 0, got {dt!r}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"simulation.duration must be finite and > 0, got {duration!r}")
    n_steps = round(duration / dt)
    if n_steps < 1 or not math.isclose(n_steps * dt, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(
            f"simulation.duration must be a whole number of steps dt={dt!r}, got {duration!r}"
        )
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"simulation.substeps must be an integer >= 1, got {substeps!r}")
    if isinstance(plant, Sequence) and plant and isinstance(plant[0], AirshipParams):
        plant_arr = np.array([p.to_array() for p in plant])  # type: ignore[union-attr]
    else:
        plant_arr = np.asarray(plant, dtype=np.float64)
    if plant_arr.ndim != 2 or plant_arr.shape[1] != len(PARAM_NAMES) or plant_arr.shape[0] < 1:
        raise ValueError(
            f"plant must have shape (n_runs, {len(PARAM_NAMES)}), got {plant_arr.shape}"
        )
    n_runs = plant_arr.shape[0]
    for n in np.flatnonzero(~_plausible_plants(plant_arr)):
        try:  # the exact check, for its message
            AirshipParams.from_array(plant_arr[n])
        except ValueError as exc:
            raise ValueError(f"plant[{n}]: {exc}") from None
    eta0_a = _as_rows("initial.eta", eta0, n_runs, 3)
    nu0_a = _as_rows("initial.nu", nu0, n_runs, 3)
    eta_d_a = _as_rows("target.eta", eta_d, n_runs, 3)
    x0 = np.ascontiguousarray(np.hstack([eta0_a, nu0_a]))
    every = save.every
    n_rows = n_steps // every + 1 if every > 0 else 0
    pack = controller.pack()
    centres, inv_width, in_scale = kernel_tables(pack.centres, pack.inv_width, pack.in_scale)
    aero_pack = aero.pack()
    traj = np.empty((n_runs, n_rows, _N_CH))
    met = np.empty((n_runs, _N_MET))
    status = np.empty(n_runs, dtype=np.int8)
    steps = np.empty(n_runs, dtype=np.int64)
    shared = (
        nominal.to_array(), float(rho), np.array(wind, dtype=np.float64), aero_pack.kind,
        aero_pack.coefficients, np.ascontiguousarray(aero_pack.table),
        _disturbance_table(disturbance, float(dt), int(n_steps), int(substeps)), pack.kind,
        pack.gains, centres, inv_width,
        in_scale, np.ascontiguousarray(pack.theta0), float(dt), int(n_steps), int(substeps),
        np.array(limits.tau_max, dtype=np.float64), float(limits.max_speed),
        float(limits.max_yaw_rate), float(tolerances.position), float(tolerances.yaw),
        int(every),
    )  # fmt: skip
    kernel = _batch_kernel if parallel else _batch_kernel_serial
    plants = np.array(plant_arr, dtype=np.float64, order="C", copy=True)  # writable, as _as_rows
    kernel(x0, eta_d_a, plants, shared, traj, met, status, steps)
    t = np.arange(n_rows, dtype=np.float64) * (dt * every) if every > 0 else np.zeros(0)
    return BatchArrays(t=t, trajectories=traj, metrics=met, status=status, steps=steps)
