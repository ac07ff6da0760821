"""The core's lane functions: the phases of a step that do not depend on the control law.

Each function works on every lane of a group at once (see :mod:`stratoship.engine.layout`):
the errors and the reference, the force mapping, the plant's right-hand side and the RK4
stages, the online metrics, the log, and a run's end. They are inlined into the kernel that
:mod:`stratoship.engine.codegen` assembles for a law. The loops walk contiguous memory with
no call and no branch on the data, so LLVM compiles them to SIMD instructions;
docs/model.md says what keeps a loop vectorisable. Nothing is contracted into fused
multiply-adds or reordered, so a run's bits do not depend on its lane count.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.control.base import MAP_FORCE, MAP_IDENTITY, MAP_MODEL, MAP_ZERO
from stratoship.engine.layout import (
    A_PREV,
    ACC,
    AIRSPEED,
    CODE,
    DELTA,
    ED,
    ED_PREV,
    ETA_D,
    FH,
    FIELD,
    JD,
    K1,
    K23,
    LAST_VIOLATION,
    M_EFFORT,
    M_EREACH,
    M_FINAL,
    M_IAE,
    M_ISE,
    M_ITAE,
    M_MAX_EXC,
    M_P95,
    M_PEAK_SPEED,
    M_PEAK_TAU,
    M_REACH,
    M_SETTLE,
    M_TURB_SIGMA,
    M_TV_A,
    M_TV_TAU,
    M_WIND_MEAN,
    M_WITHIN_1,
    M_WITHIN_5,
    M_ZERO,
    MET,
    MINV,
    N_MET,
    P2,
    PSI,
    REF,
    REF_DDOT,
    REF_DOT,
    SIGN0,
    SP,
    ST,
    SV,
    TAU,
    TAU_PREV,
    TURB_AT,
    TURB_NEXT,
    TURB_NOW,
    WIND_NOW,
    A,
    C,
    E,
    P,
    R,
    S,
    U,
    V,
    X,
    Y,
)
from stratoship.model.aero import AERO_DEFAULT
from stratoship.model.airship import mass_matrix_inverse, n_vector, n_vector_default
from stratoship.model.kinematics import (
    ROTATE_TAYLOR_MAX,
    body_to_earth,
    earth_to_body,
    j_dot_nu,
    rotate_small,
    rotate_taylor,
    wrap_angle,
)

__all__ = [
    "accumulate_lanes",
    "advance_lanes",
    "copy_lanes",
    "derivative_lanes",
    "errors_lanes",
    "feed_forward_lanes",
    "finish_lane",
    "force_lanes",
    "init_lane",
    "keep_previous_lanes",
    "log_lane",
    "metrics_lanes",
    "park_lane",
    "rotate_lanes",
    "stage_lanes",
    "status_lanes",
]

FloatArray = npt.NDArray[np.float64]


@njit(cache=True, inline="always", error_model="numpy")
def init_lane(
    W: FloatArray, L: int, n: int, x0: FloatArray, p: FloatArray, eta_d: FloatArray
) -> None:
    """Lane ``n`` at the start of its run: state ``x0`` (6), airship ``p`` (9), target.

    The reference block starts as the target; a moving reference overwrites it at every
    sample (``eta_d`` is then the run's offset from the scenario's path).
    """
    for j in range(6):
        W[(X + j) * L + n] = x0[j]
    W[C * L + n] = math.cos(x0[2])
    W[S * L + n] = math.sin(x0[2])
    Minv = mass_matrix_inverse(p)
    for j in range(9):
        W[(P + j) * L + n] = p[j]
        W[(MINV + j) * L + n] = Minv[j // 3, j % 3]
    W[K23 * L + n] = p[8] ** (2.0 / 3.0)
    for i in range(3):
        W[(ETA_D + i) * L + n] = eta_d[i]
        W[(REF + i) * L + n] = eta_d[i]
        W[(MET + M_REACH + i) * L + n] = np.nan
        W[(MET + M_EREACH + i) * L + n] = np.nan
        W[(MET + M_ZERO + i) * L + n] = np.nan
    W[LAST_VIOLATION * L + n] = -1.0
    W[(MET + M_P95) * L + n] = np.nan


@njit(cache=True, inline="always", error_model="numpy")
def errors_lanes(W: FloatArray, L: int, tracking: bool, ref_tab: FloatArray, row: int) -> None:
    """The errors every law reads: ``e = eta - eta_d(t)`` (yaw wrapped), ``e_dot``, ``J_dot nu``.

    With a moving reference (``tracking``) the lane's reference is ``ref_tab[row, 0:3]`` (the
    scenario's path at this sample) plus its own offset, ``e_dot = eta_dot - eta_d_dot`` and
    the feed-forward ``eta_d_ddot`` is ``ref_tab[row, 6:9]``; with a constant target nothing
    is added or subtracted, so the arithmetic is that of a fixed set-point.
    """
    if tracking:
        for i in range(3):
            for n in range(L):
                W[(REF + i) * L + n] = ref_tab[row, i] + W[(ETA_D + i) * L + n]
                W[(REF_DOT + i) * L + n] = ref_tab[row, 3 + i]
                W[(REF_DDOT + i) * L + n] = ref_tab[row, 6 + i]
    for n in range(L):
        c = W[C * L + n]
        s = W[S * L + n]
        u = W[U * L + n]
        v = W[V * L + n]
        r = W[R * L + n]
        W[E * L + n] = W[X * L + n] - W[REF * L + n]
        W[(E + 1) * L + n] = W[Y * L + n] - W[(REF + 1) * L + n]
        W[ED * L + n], W[(ED + 1) * L + n] = body_to_earth(c, s, u, v)
        W[(ED + 2) * L + n] = r
        W[JD * L + n], W[(JD + 1) * L + n] = j_dot_nu(c, s, u, v, r)
    for n in range(L):
        W[(E + 2) * L + n] = wrap_angle(W[PSI * L + n] - W[(REF + 2) * L + n])
    if tracking:
        for n in range(L):
            W[ED * L + n] -= W[REF_DOT * L + n]
            W[(ED + 1) * L + n] -= W[(REF_DOT + 1) * L + n]
            W[(ED + 2) * L + n] -= W[(REF_DOT + 2) * L + n]


@njit(cache=True, inline="always", error_model="numpy")
def feed_forward_lanes(W: FloatArray, L: int, tracking: bool) -> None:
    """``a += eta_d_ddot`` (the tracking form's feed-forward; nothing for a fixed target)."""
    if tracking:
        for n in range(L):
            W[A * L + n] += W[REF_DDOT * L + n]
            W[(A + 1) * L + n] += W[(REF_DDOT + 1) * L + n]
            W[(A + 2) * L + n] += W[(REF_DDOT + 2) * L + n]


@njit(cache=True, inline="always", error_model="numpy")
def force_lanes(
    W: FloatArray,
    L: int,
    mapping: int,
    M_hat: FloatArray,
    p_hat: FloatArray,
    K23_hat: float,
    rho: float,
    aero_kind: int,
    aero_c: FloatArray,
    aero_table: FloatArray,
    tau_max: FloatArray,
) -> None:
    """The body force from the law's output, clipped to the actuator limits.

    ``MAP_MODEL``: ``tau = M_hat J^T (a - J_dot nu) + N_hat(nu)``; ``MAP_INERTIA``: without
    ``N_hat``; ``MAP_IDENTITY``: ``J^T (a - J_dot nu)``; ``MAP_FORCE``: the law wrote tau
    itself; ``MAP_ZERO``: no force (open loop, no clipping). The controller's model is the
    nominal parameters ``p_hat`` with no knowledge of the wind. One loop per mapping, chosen
    outside it, so that no loop branches on the mapping.
    """
    M = (M_hat[0, 0], M_hat[0, 1], M_hat[0, 2], M_hat[1, 0], M_hat[1, 1], M_hat[1, 2],
         M_hat[2, 0], M_hat[2, 1], M_hat[2, 2])  # scalars, not loads in the loops  # fmt: skip
    if mapping == MAP_ZERO:
        for i in range(3):
            for n in range(L):
                W[(TAU + i) * L + n] = 0.0
    elif mapping == MAP_FORCE:
        for n in range(L):
            W[TAU * L + n] = _clip(W[TAU * L + n], tau_max[0])
            W[(TAU + 1) * L + n] = _clip(W[(TAU + 1) * L + n], tau_max[1])
            W[(TAU + 2) * L + n] = _clip(W[(TAU + 2) * L + n], tau_max[2])
    elif mapping == MAP_IDENTITY:
        for n in range(L):
            _force_lane(W, L, n, False, False, M, p_hat, K23_hat, rho, aero_kind, aero_c,
                        aero_table, tau_max)  # fmt: skip
    elif mapping == MAP_MODEL:
        if L > 1 and aero_kind == AERO_DEFAULT:  # (a core of fixed L keeps one of the two)
            coefficients = (aero_c[0], aero_c[1], aero_c[2], aero_c[3])  # scalars, not loads
            for n in range(L):
                _force_lane(W, L, n, True, True, M, p_hat, K23_hat, rho, AERO_DEFAULT,
                            coefficients, aero_table, tau_max)  # fmt: skip
        else:
            for n in range(L):
                _force_lane(W, L, n, True, True, M, p_hat, K23_hat, rho, aero_kind, aero_c,
                            aero_table, tau_max)  # fmt: skip
    else:  # MAP_INERTIA
        for n in range(L):
            _force_lane(W, L, n, True, False, M, p_hat, K23_hat, rho, aero_kind, aero_c,
                        aero_table, tau_max)  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def _force_lane(
    W: FloatArray,
    L: int,
    n: int,
    inertia: bool,
    model: bool,
    M: tuple[float, ...],
    p_hat: FloatArray,
    K23_hat: float,
    rho: float,
    aero_kind: int,
    aero_c: FloatArray | tuple[float, ...],
    aero_table: FloatArray,
    tau_max: FloatArray,
) -> None:
    """:func:`force_lanes` for lane ``n`` (``inertia``, ``model``: constants at each use;
    ``M`` the nominal mass matrix, row-major)."""
    c = W[C * L + n]
    s = W[S * L + n]
    b_u, b_v = earth_to_body(
        c, s, W[A * L + n] - W[JD * L + n], W[(A + 1) * L + n] - W[(JD + 1) * L + n]
    )
    b_r = W[(A + 2) * L + n]
    if not inertia:
        tau_u, tau_v, tau_r = b_u, b_v, b_r
    else:
        tau_u = M[0] * b_u + M[1] * b_v + M[2] * b_r
        tau_v = M[3] * b_u + M[4] * b_v + M[5] * b_r
        tau_r = M[6] * b_u + M[7] * b_v + M[8] * b_r
        if model:  # the nominal N_hat(nu), inlined over several lanes
            u = W[U * L + n]
            v = W[V * L + n]
            r = W[R * L + n]
            if L > 1 and aero_kind == AERO_DEFAULT:
                N_u, N_v, N_r = n_vector_default(
                    p_hat[0], p_hat[1], p_hat[2], p_hat[5], p_hat[6], p_hat[8], K23_hat, rho,
                    aero_c, u, v, r, 0.0, 0.0,
                )  # fmt: skip
            else:
                N_u, N_v, N_r = n_vector(
                    p_hat[0], p_hat[1], p_hat[2], p_hat[5], p_hat[6], p_hat[8], K23_hat, rho,
                    aero_kind, aero_c, aero_table, u, v, r, 0.0, 0.0,
                )  # fmt: skip
            tau_u += N_u
            tau_v += N_v
            tau_r += N_r
    W[TAU * L + n] = _clip(tau_u, tau_max[0])
    W[(TAU + 1) * L + n] = _clip(tau_v, tau_max[1])
    W[(TAU + 2) * L + n] = _clip(tau_r, tau_max[2])


@njit(cache=True, inline="always")
def _clip(value: float, limit: float) -> float:
    """``value`` clipped to ``[-limit, limit]``; NaN stays NaN."""
    return limit if value > limit else (-limit if value < -limit else value)


@njit(cache=True, inline="always", error_model="numpy")
def keep_previous_lanes(W: FloatArray, L: int) -> None:
    """Remember this sample's ``e_dot`` for the next one (the backward differences)."""
    for n in range(L):
        W[ED_PREV * L + n] = W[ED * L + n]
        W[(ED_PREV + 1) * L + n] = W[(ED + 1) * L + n]
        W[(ED_PREV + 2) * L + n] = W[(ED + 2) * L + n]


@njit(cache=True, inline="always", error_model="numpy")
def metrics_lanes(
    W: FloatArray, L: int, k: int, t: float, n_steps: int, dt: float,
    tol: tuple[float, float, float], radii: tuple[float, float], station: bool,
    p2: FloatArray,
) -> None:  # fmt: skip
    """Update every lane's online metrics with sample ``k`` (see :mod:`stratoship.metrics`).

    ``radii`` are those of ``within_1km`` and ``within_5km`` (m); ``station`` adds the
    excursion's 95th percentile (:func:`p_square_update`, on a lane's markers copied into
    the scratch ``p2``, shape (10,)).
    """
    step = 1.0 if k < n_steps else 0.0  # the fractions of time: a count of the steps
    for n in range(L):
        e_x = W[E * L + n]
        e_y = W[(E + 1) * L + n]
        u = W[U * L + n]
        v = W[V * L + n]
        d = math.sqrt(e_x * e_x + e_y * e_y)
        outside = d > tol[0] or abs(W[(E + 2) * L + n]) > tol[2]
        W[LAST_VIOLATION * L + n] = k if outside else W[LAST_VIOLATION * L + n]
        speed = math.sqrt(u * u + v * v)
        peak = W[(MET + M_PEAK_SPEED) * L + n]
        W[(MET + M_PEAK_SPEED) * L + n] = speed if speed > peak else peak
        W[(MET + M_WITHIN_1) * L + n] += step if d <= radii[0] else 0.0
        W[(MET + M_WITHIN_5) * L + n] += step if d <= radii[1] else 0.0
        far = W[(MET + M_MAX_EXC) * L + n]
        W[(MET + M_MAX_EXC) * L + n] = d if d > far else far
    if station:
        for n in range(L):
            e_x = W[E * L + n]
            e_y = W[(E + 1) * L + n]
            for j in range(10):
                p2[j] = W[(P2 + j) * L + n]
            W[(MET + M_P95) * L + n] = p_square_update(p2, k, math.sqrt(e_x * e_x + e_y * e_y))
            for j in range(10):
                W[(P2 + j) * L + n] = p2[j]
    for i in range(3):
        tol_i = tol[i]
        for n in range(L):
            si = W[(SV + i) * L + n]
            e = W[(E + i) * L + n]
            ae = abs(e)
            a = W[(A + i) * L + n]
            tau = W[(TAU + i) * L + n]
            sgn = 1.0 if si > 0.0 else (-1.0 if si < 0.0 else 0.0)
            sgn0 = sgn if k == 0 else W[(SIGN0 + i) * L + n]
            W[(SIGN0 + i) * L + n] = sgn0
            # reaching: the first sample where s is 0 or has left its initial sign
            reach = W[(MET + M_REACH + i) * L + n]
            now = reach != reach and (sgn == 0.0 or sgn != sgn0)
            reach = t if now else reach
            W[(MET + M_REACH + i) * L + n] = reach
            W[(MET + M_EREACH + i) * L + n] = ae if now else W[(MET + M_EREACH + i) * L + n]
            zero = W[(MET + M_ZERO + i) * L + n]
            zero_now = reach == reach and zero != zero and ae <= tol_i
            W[(MET + M_ZERO + i) * L + n] = t if zero_now else zero
            if k < n_steps:
                W[(MET + M_IAE + i) * L + n] += ae * dt
                W[(MET + M_ISE + i) * L + n] += ae * ae * dt
                W[(MET + M_ITAE + i) * L + n] += t * ae * dt
                W[(MET + M_EFFORT + i) * L + n] += abs(tau) * dt
            if k > 0:
                W[(MET + M_TV_A + i) * L + n] += abs(a - W[(A_PREV + i) * L + n])
                W[(MET + M_TV_TAU + i) * L + n] += abs(tau - W[(TAU_PREV + i) * L + n])
            peak = W[(MET + M_PEAK_TAU + i) * L + n]
            W[(MET + M_PEAK_TAU + i) * L + n] = abs(tau) if abs(tau) > peak else peak
            W[(MET + M_FINAL + i) * L + n] = e
            W[(A_PREV + i) * L + n] = a
            W[(TAU_PREV + i) * L + n] = tau


#: The P-square markers' desired-position increments for the 95th percentile.
_P2_DN: Final = (0.0, 0.475, 0.95, 0.975, 1.0)


@njit(cache=True, error_model="numpy")
def p_square_update(q: FloatArray, k: int, x: float) -> float:  # pragma: no cover
    """Feed observation ``k`` (the ``k + 1``-th), ``x``, to a P-square estimate of the 95th
    percentile held in ``q``; return the estimate.

    The P-square algorithm (Jain & Chlamtac, "The P^2 algorithm for dynamic calculation of
    quantiles and histograms without storing observations", CACM 28(10), 1985): five
    markers, heights ``q[0:5]`` and positions ``q[5:10]`` (1-based counts, as floats), the
    middle one the estimate, moved by piecewise-parabolic interpolation as the observations
    arrive. Memory O(1); the first five observations are kept and sorted. Mirrored by
    :func:`stratoship.metrics.p_square`.

    ``q`` is a small array of the caller's, not the work array: a call that is not inlined
    and takes the work array takes its pointer out of the kernel, and LLVM's no-alias
    assumptions about it with it (docs/model.md, "the P-square lesson").
    """
    if k < 5:
        q[k] = x
        if k < 4:
            best = x  # fewer than five observations: the largest so far
            for j in range(k):
                v = q[j]
                best = v if v > best else best
            return best
        for i in range(1, 5):  # insertion sort of the first five
            v = q[i]
            j = i - 1
            while j >= 0 and q[j] > v:
                q[j + 1] = q[j]
                j -= 1
            q[j + 1] = v
        for i in range(5):
            q[5 + i] = i + 1.0
        middle: float = q[2]
        return middle
    # the cell of x; extend the extremes
    if x < q[0]:
        q[0] = x
        c = 0
    elif x >= q[4]:
        q[4] = x
        c = 3
    else:
        c = 0
        while c < 3 and x >= q[c + 1]:
            c += 1
    for i in range(c + 1, 5):
        q[5 + i] += 1.0
    count = k + 1.0  # observations so far, this one included
    for i in range(1, 4):
        h = q[i]
        m = q[5 + i]
        m_lo = q[5 + i - 1]
        m_hi = q[5 + i + 1]
        delta = 1.0 + (count - 1.0) * _P2_DN[i] - m
        if (delta >= 1.0 and m_hi - m > 1.0) or (delta <= -1.0 and m_lo - m < -1.0):
            sgn = 1.0 if delta > 0.0 else -1.0
            h_lo = q[i - 1]
            h_hi = q[i + 1]
            parabolic = h + sgn / (m_hi - m_lo) * (
                (m - m_lo + sgn) * (h_hi - h) / (m_hi - m)
                + (m_hi - m - sgn) * (h - h_lo) / (m - m_lo)
            )
            if h_lo < parabolic < h_hi:
                q[i] = parabolic
            elif sgn > 0.0:
                q[i] = h + (h_hi - h) / (m_hi - m)
            else:
                q[i] = h - (h_lo - h) / (m_lo - m)
            q[5 + i] = m + sgn
    estimate: float = q[2]
    return estimate


@njit(cache=True, inline="always", error_model="numpy")
def log_lane(W: FloatArray, L: int, n: int, traj: FloatArray, slot: int, row_i: int) -> None:
    """Write lane ``n``'s logged signals (:data:`stratoship.engine.CHANNELS`) into
    ``traj[slot, row_i]`` (indexed, not through a view: a view costs an atomic reference
    count per sample)."""
    for j in range(6):
        traj[slot, row_i, j] = W[(X + j) * L + n]
    for i in range(3):
        traj[slot, row_i, 6 + i] = W[(TAU + i) * L + n]
        traj[slot, row_i, 9 + i] = W[(A + i) * L + n]
        traj[slot, row_i, 12 + i] = W[(SV + i) * L + n]
        traj[slot, row_i, 16 + i] = W[(FH + i) * L + n]
        traj[slot, row_i, 22 + i] = W[(E + i) * L + n]
    s0 = W[SV * L + n]
    s1 = W[(SV + 1) * L + n]
    s2 = W[(SV + 2) * L + n]
    traj[slot, row_i, 15] = 0.5 * (s0 * s0 + s1 * s1 + s2 * s2)
    c = W[C * L + n]
    s = W[S * L + n]
    u_dot = W[(K1 + 3) * L + n]
    v_dot = W[(K1 + 4) * L + n]
    eta_dd_x = W[JD * L + n] + c * u_dot - s * v_dot
    eta_dd_y = W[(JD + 1) * L + n] + s * u_dot + c * v_dot
    traj[slot, row_i, 19] = eta_dd_x - W[A * L + n]
    traj[slot, row_i, 20] = eta_dd_y - W[(A + 1) * L + n]
    traj[slot, row_i, 21] = W[(K1 + 5) * L + n] - W[(A + 2) * L + n]
    traj[slot, row_i, 25] = W[WIND_NOW * L + n]
    traj[slot, row_i, 26] = W[(WIND_NOW + 1) * L + n]
    traj[slot, row_i, 27] = W[AIRSPEED * L + n]
    traj[slot, row_i, 28] = W[TURB_AT * L + n]
    traj[slot, row_i, 29] = W[(TURB_AT + 1) * L + n]


@njit(cache=True, inline="always", error_model="numpy")
def finish_lane(
    W: FloatArray,
    L: int,
    n: int,
    run: int,
    slot: int,
    code: int,
    k_end: int,
    dt: float,
    n_steps: int,
    every: int,
    traj: FloatArray,
    met: FloatArray,
    status: npt.NDArray[np.int8],
    steps: npt.NDArray[np.int64],
) -> None:
    """Write lane ``n``'s results as run ``run``'s: ``code`` 0 (done) or the failure status.

    A failed run (``k_end`` samples simulated) gets NaN in its rows past ``k_end`` (in
    ``traj[slot]``, if ``slot >= 0``), no settling time and its chattering averaged over the
    time it ran.
    """
    out = met[run]
    for j in range(N_MET):
        out[j] = W[(MET + j) * L + n]
    if code != 0:
        if slot >= 0:
            first = -(-k_end // every) if every > 0 else 0  # first row not reached: ceil
            rows = traj[slot]
            for row_i in range(first, rows.shape[0]):
                for c in range(rows.shape[1]):
                    rows[row_i, c] = np.nan
        out[M_SETTLE] = np.nan
        t_run = (k_end - 1) * dt
        for i in range(3):
            out[M_TV_A + i] = out[M_TV_A + i] / t_run if t_run > 0.0 else np.nan
            out[M_TV_TAU + i] = out[M_TV_TAU + i] / t_run if t_run > 0.0 else np.nan
        out[M_WIND_MEAN] = out[M_WIND_MEAN] / t_run if t_run > 0.0 else np.nan
        out[M_TURB_SIGMA] = math.sqrt(out[M_TURB_SIGMA] / t_run) if t_run > 0.0 else np.nan
        out[M_WITHIN_1] = out[M_WITHIN_1] / k_end  # of the k_end samples it flew
        out[M_WITHIN_5] = out[M_WITHIN_5] / k_end
        status[run] = code
        steps[run] = k_end - 1
        return
    last_violation = int(W[LAST_VIOLATION * L + n])
    if last_violation < 0:
        out[M_SETTLE] = 0.0
    elif last_violation < n_steps:
        out[M_SETTLE] = (last_violation + 1) * dt
    else:
        out[M_SETTLE] = np.nan
    t_end = n_steps * dt
    for i in range(3):
        out[M_TV_A + i] /= t_end
        out[M_TV_TAU + i] /= t_end
    out[M_WIND_MEAN] /= t_end
    out[M_TURB_SIGMA] = math.sqrt(out[M_TURB_SIGMA] / t_end)
    out[M_WITHIN_1] /= n_steps
    out[M_WITHIN_5] /= n_steps
    status[run] = 0
    steps[run] = n_steps


@njit(cache=True, inline="always")
def park_lane(W: FloatArray, L: int, n: int) -> None:
    """Park a failed lane at rest on its target (its results are written; it only idles)."""
    for i in range(3):
        W[(X + i) * L + n] = W[(REF + i) * L + n]
        W[(U + i) * L + n] = 0.0
        W[(ED_PREV + i) * L + n] = 0.0
    W[C * L + n] = math.cos(W[PSI * L + n])
    W[S * L + n] = math.sin(W[PSI * L + n])


@njit(cache=True, inline="always", error_model="numpy")
def derivative_lanes(
    W: FloatArray,
    L: int,
    src: int,
    d_u: float,
    d_v: float,
    d_r: float,
    rho: float,
    wind: FloatArray,
    wind_row: int,
    wind_on: bool,
    field_on: bool,
    theta: float,
    turb_rate: float,
    aero_kind: int,
    aero_c: FloatArray,
    aero_table: FloatArray,
    dst: int,
) -> None:
    """Right-hand side of (1)-(2) with the wind (docs/model.md) for every lane, into
    ``W[dst .. dst + 6]``.

    ``x_dot, y_dot = J(psi) [u, v]``, ``psi_dot = r`` and
    ``M nu_dot = tau + tau_d - N(nu, nu_r) + M_A nu_w_dot + rho K [R^T a_w, 0]`` at the state
    ``(u, v, r, cos psi, sin psi)`` held in ``W[src .. src + 5]``, with the lane's tau and
    the batch's ``tau_d = (d_u, d_v, d_r)``. The wind: the uniform part
    ``wind[wind_row] = [w_x, w_y, dw_x/dt, dw_y/dt]`` (earth frame) plus the lane's
    body-axis turbulence at the fraction ``theta`` of its sample interval (rate
    ``(g_next - g_now) turb_rate``); ``nu_w = [R^T w + g, 0]``,
    ``nu_w_dot = R^T dw/dt + r [v_w, -u_w] + g_dot`` (``u_w, v_w`` the uniform part in body
    axes) and the Froude-Krylov acceleration ``a_w = dw/dt`` (frozen turbulence moves no
    air parcel: its ``a_w`` is zero). A wind field (``field_on``) adds the lane's ``w_f``, its
    rate along the path ``dw_f/dt + (grad w_f) eta_dot`` and the air's acceleration
    ``dw_f/dt + (grad w_f) w`` from the ``field`` block, which
    :func:`stratoship.engine.wind_lanes.field_lanes` fills at the stage's (x, y, t).
    Without any wind (``wind_on`` false) the still-air
    equations, with the bits they always had. Over several lanes the default aerodynamics
    get a loop of their own with nothing but arithmetic in it, which vectorises (and one
    more in still air, where the wind's terms fold away: measured 2 % of a batch); one lane
    (measured faster so) and the other models call
    :func:`stratoship.model.aero.aero_forces`. The arithmetic is the same.
    """
    w = (wind[wind_row, 0], wind[wind_row, 1], wind[wind_row, 2], wind[wind_row, 3])
    if L > 1 and aero_kind == AERO_DEFAULT:
        coefficients = (aero_c[0], aero_c[1], aero_c[2], aero_c[3])  # scalars, not loads
        if wind_on:
            for n in range(L):
                _derivative_lane(W, L, n, src, d_u, d_v, d_r, rho, w, True, field_on, theta,
                                 turb_rate, AERO_DEFAULT, coefficients, aero_table,
                                 dst)  # fmt: skip
        else:  # still air: the wind's terms are constants that fold away
            for n in range(L):
                _derivative_lane(W, L, n, src, d_u, d_v, d_r, rho, w, False, False, 0.0, 0.0,
                                 AERO_DEFAULT, coefficients, aero_table, dst)  # fmt: skip
    else:
        for n in range(L):
            _derivative_lane(W, L, n, src, d_u, d_v, d_r, rho, w, wind_on, field_on, theta,
                             turb_rate, aero_kind, aero_c, aero_table, dst)  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def _derivative_lane(
    W: FloatArray,
    L: int,
    n: int,
    src: int,
    d_u: float,
    d_v: float,
    d_r: float,
    rho: float,
    w: tuple[float, float, float, float],
    wind_on: bool,
    field_on: bool,
    theta: float,
    turb_rate: float,
    aero_kind: int,
    aero_c: FloatArray | tuple[float, ...],
    aero_table: FloatArray,
    dst: int,
) -> None:
    """:func:`derivative_lanes` for lane ``n`` (``aero_kind`` a constant where it can be)."""
    u = W[src * L + n]
    v = W[(src + 1) * L + n]
    r = W[(src + 2) * L + n]
    c = W[(src + 3) * L + n]
    s = W[(src + 4) * L + n]
    # the wind that moves with the earth: uniform, plus a field where there is one
    w_x = w[0] + W[FIELD * L + n] if field_on else w[0]
    w_y = w[1] + W[(FIELD + 1) * L + n] if field_on else w[1]
    rate_x = w[2] + W[(FIELD + 2) * L + n] if field_on else w[2]  # along the path
    rate_y = w[3] + W[(FIELD + 3) * L + n] if field_on else w[3]
    acc_x = w[2] + W[(FIELD + 4) * L + n] if field_on else w[2]  # of the air
    acc_y = w[3] + W[(FIELD + 5) * L + n] if field_on else w[3]
    u_w, v_w = earth_to_body(c, s, w_x, w_y)  # in body axes
    m, m_u, m_v = W[P * L + n], W[(P + 1) * L + n], W[(P + 2) * L + n]
    x_G, y_G, K = W[(P + 5) * L + n], W[(P + 6) * L + n], W[(P + 8) * L + n]
    # the wind's inertia terms M_A nu_w_dot + rho K R^T a_w (used only if wind_on)
    g_u0 = W[TURB_NOW * L + n]
    g_v0 = W[(TURB_NOW + 1) * L + n]
    dg_u = W[TURB_NEXT * L + n] - g_u0
    dg_v = W[(TURB_NEXT + 1) * L + n] - g_v0
    p_u, p_v = earth_to_body(c, s, rate_x, rate_y)  # R^T dw/dt along the path
    a_u, a_v = earth_to_body(c, s, acc_x, acc_y)  # R^T a_w
    rho_K = rho * K
    f_u = m_u * (p_u + r * v_w + turb_rate * dg_u) + rho_K * a_u
    f_v = m_v * (p_v - r * u_w + turb_rate * dg_v) + rho_K * a_v
    u_w = u_w + theta * dg_u + g_u0 if wind_on else u_w
    v_w = v_w + theta * dg_v + g_v0 if wind_on else v_w
    if L > 1 and aero_kind == AERO_DEFAULT:
        N_u, N_v, N_r = n_vector_default(m, m_u, m_v, x_G, y_G, K, W[K23 * L + n], rho, aero_c,
                                         u, v, r, u_w, v_w)  # fmt: skip
    else:
        N_u, N_v, N_r = n_vector(m, m_u, m_v, x_G, y_G, K, W[K23 * L + n], rho, aero_kind,
                                 aero_c, aero_table, u, v, r, u_w, v_w)  # fmt: skip
    b_u = W[TAU * L + n] + d_u - N_u
    b_v = W[(TAU + 1) * L + n] + d_v - N_v
    b_r = W[(TAU + 2) * L + n] + d_r - N_r
    b_u = b_u + f_u if wind_on else b_u
    b_v = b_v + f_v if wind_on else b_v
    for i in range(3):
        W[(dst + 3 + i) * L + n] = (
            W[(MINV + 3 * i) * L + n] * b_u
            + W[(MINV + 3 * i + 1) * L + n] * b_v
            + W[(MINV + 3 * i + 2) * L + n] * b_r
        )
    W[dst * L + n], W[(dst + 1) * L + n] = body_to_earth(c, s, u, v)
    W[(dst + 2) * L + n] = r


@njit(cache=True, inline="always", error_model="numpy")
def rotate_lanes(W: FloatArray, L: int, dst: int) -> None:
    """``W[dst], W[dst + 1] = cos, sin(psi + delta)`` for every lane (psi from C, S).

    :func:`rotate_taylor` for all lanes (vectorised), then :func:`rotate_small` for the rare
    lane whose ``|delta|`` is too large for the series (a call, so a loop of its own).
    """
    for n in range(L):
        W[dst * L + n], W[(dst + 1) * L + n] = rotate_taylor(
            W[C * L + n], W[S * L + n], W[DELTA * L + n]
        )
    n_large = 0
    for n in range(L):  # a count first (vectorised): the angle is almost never large
        n_large += not abs(W[DELTA * L + n]) < ROTATE_TAYLOR_MAX
    if n_large == 0:
        return
    for n in range(L):
        delta = W[DELTA * L + n]
        if not abs(delta) < ROTATE_TAYLOR_MAX:
            W[dst * L + n], W[(dst + 1) * L + n] = rotate_small(W[C * L + n], W[S * L + n], delta)


@njit(cache=True, inline="always", error_model="numpy")
def copy_lanes(W: FloatArray, L: int, src: int, dst: int, size: int) -> None:
    """``W[dst .. dst + size] = W[src .. src + size]`` for every lane (so that the functions
    after it read a block at a constant place: LLVM vectorises a loop whose reads and
    writes it can tell apart, not one whose source is known at run time only)."""
    for j in range(size):
        for n in range(L):
            W[(dst + j) * L + n] = W[(src + j) * L + n]


@njit(cache=True, inline="always", error_model="numpy")
def stage_lanes(W: FloatArray, L: int, d: int, h: float) -> None:
    """The next RK4 stage's state ``nu + h k``, ``psi + h k_psi``, ``(x, y) + h k_xy``
    (``k`` in ``W[d ..]``)."""
    for n in range(L):
        W[ST * L + n] = W[U * L + n] + h * W[(d + 3) * L + n]
        W[(ST + 1) * L + n] = W[V * L + n] + h * W[(d + 4) * L + n]
        W[(ST + 2) * L + n] = W[R * L + n] + h * W[(d + 5) * L + n]
        W[DELTA * L + n] = h * W[(d + 2) * L + n]
        W[SP * L + n] = W[X * L + n] + h * W[d * L + n]
        W[(SP + 1) * L + n] = W[Y * L + n] + h * W[(d + 1) * L + n]
    rotate_lanes(W, L, ST + 3)


@njit(cache=True, inline="always", error_model="numpy")
def accumulate_lanes(W: FloatArray, L: int, d: int, weight: float, first: bool) -> None:
    """``acc = k1`` (``first``), then ``acc += weight k`` for the stages in order."""
    if first:
        for j in range(6):
            for n in range(L):
                W[(ACC + j) * L + n] = W[(d + j) * L + n]
        return
    for n in range(L):  # one loop, six statements: too big to unroll, so it vectorises
        W[ACC * L + n] += weight * W[d * L + n]
        W[(ACC + 1) * L + n] += weight * W[(d + 1) * L + n]
        W[(ACC + 2) * L + n] += weight * W[(d + 2) * L + n]
        W[(ACC + 3) * L + n] += weight * W[(d + 3) * L + n]
        W[(ACC + 4) * L + n] += weight * W[(d + 4) * L + n]
        W[(ACC + 5) * L + n] += weight * W[(d + 5) * L + n]


@njit(cache=True, inline="always", error_model="numpy")
def advance_lanes(W: FloatArray, L: int, w: float) -> None:
    """The RK4 step's end: ``state += w acc`` and the heading's cos/sin rotated by dpsi."""
    for n in range(L):
        W[X * L + n] += w * W[ACC * L + n]
        W[Y * L + n] += w * W[(ACC + 1) * L + n]
        dpsi = w * W[(ACC + 2) * L + n]
        W[PSI * L + n] += dpsi
        W[DELTA * L + n] = dpsi
        W[U * L + n] += w * W[(ACC + 3) * L + n]
        W[V * L + n] += w * W[(ACC + 4) * L + n]
        W[R * L + n] += w * W[(ACC + 5) * L + n]
    rotate_lanes(W, L, ST + 3)
    for n in range(L):
        c = W[(ST + 3) * L + n]
        s = W[(ST + 4) * L + n]
        # one Newton step on 1/|(c, s)| keeps the pair on the unit circle
        norm = 1.5 - 0.5 * (c * c + s * s)
        W[C * L + n] = c * norm
        W[S * L + n] = s * norm


@njit(cache=True, inline="always", error_model="numpy")
def status_lanes(W: FloatArray, L: int, max_speed: float, max_yaw_rate: float) -> int:
    """Each lane's status after a step into the code block (0 ok, 1 diverged, 2 non-finite).

    Returns the number of lanes whose code is not 0.
    """
    n_bad = 0
    for n in range(L):
        x = W[X * L + n]
        y = W[Y * L + n]
        psi = W[PSI * L + n]
        u = W[U * L + n]
        v = W[V * L + n]
        r = W[R * L + n]
        finite = (
            math.isfinite(x) and math.isfinite(y) and math.isfinite(psi)
            and math.isfinite(u) and math.isfinite(v) and math.isfinite(r)
        )  # fmt: skip
        code = (
            2 if not finite
            else (1 if math.sqrt(u * u + v * v) > max_speed or abs(r) > max_yaw_rate else 0)
        )  # fmt: skip
        W[CODE * L + n] = code
        n_bad += code != 0
    return n_bad
