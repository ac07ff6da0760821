"""The actuators' lane functions: allocation at the sample, the actuator states in the RK4.

With an ``[actuators]`` layout (:class:`stratoship.engine.config.Actuation`, ``on``), the
law's force ``tau`` (after the force mapping and the ``tau_max`` clip) is the *demand*: at
each controller sample it is allocated to thrust and angle commands by the compiled
:func:`stratoship.actuators.kernels.allocate_lane`, and the plant feels only what the
propellers deliver from their states. Each propeller carries two plant states, its thrust
``T`` and its angle ``alpha``, integrated by the same RK4 steps as the airship (the
derivatives (A1)-(A2) of :mod:`stratoship.actuators.dynamics`: a first-order lag with a
rate limit, a slew-limited swivel); at each RK4 stage the body force is

    tau = sum_i T_i [cos a_i, sin a_i, x_i sin a_i - y_i cos a_i] + sum_f [0, F_f, x_f F_f]

with the fins' side forces ``F_f = Q S C_L_delta delta_f`` held over the step (a fin has no
servo dynamics in the layout model; its authority is that of the dynamic pressure ``Q`` of
the airspeed at the sample).

A group's actuator state lives in three arrays the caller owns, like the work array
(:mod:`stratoship.engine.layout`): ``AS`` (:data:`N_AS`, n_propellers, L) the propellers'
states, commands, RK4 stage values and sums; ``AF`` (:data:`N_AF`, n_fins, L) the fins'
deflections and forces; ``AX`` (:func:`ax_rows`, L) each lane's demand, residual,
saturation, power and online metrics (the first :data:`N_AX` rows), then the warm starts of
its two allocations. Not used (not even touched) without a layout, so a scenario
without actuators keeps its bits.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.actuators.dynamics import lag_rate_step_scalar
from stratoship.actuators.kernels import allocate_lane, borrowed
from stratoship.actuators.power import DAY_S, J_PER_KWH, ideal_power_scalar
from stratoship.engine.config import ACTUATOR_CHANNELS, Actuation, ActuatorScratch
from stratoship.engine.layout import AIRSPEED, TAU, WIND_NOW, C, R, S, U, V

__all__ = [
    "N_AF",
    "N_AS",
    "N_AX",
    "N_LOG",
    "act_advance_lanes",
    "act_copy_states",
    "act_finish_lane",
    "act_force_lanes",
    "act_init_lane",
    "act_log_lane",
    "act_rk4_lanes",
    "act_sample_lanes",
    "ax_rows",
]

FloatArray = npt.NDArray[np.float64]

# rows of AS, per propeller: states, commands, RK4 stage values, RK4 sums
AS_T = 0  # thrust, N
AS_A = 1  # angle, rad
AS_TC = 2  # thrust command, N (held over the sample)
AS_AC = 3  # angle command, rad
AS_TS = 4  # thrust at the RK4 stage
AS_AS = 5  # angle at the RK4 stage
AS_TK = 6  # k1 + 2 k2 + 2 k3 + k4 of the thrust
AS_AK = 7  # ... of the angle
N_AS = 8
# rows of AF, per fin
AF_DELTA = 0  # deflection, rad
AF_FORCE = 1  # side force held over the step, N
N_AF = 2
# rows of AX, per lane
AX_DEM = 0  # the law's demand (3), N, N, N m
AX_RES = 3  # demand - B f of the allocation (3)
AX_SAT = 6  # 1 where the allocation was saturated (status != 0)
AX_POWER = 7  # total shaft power at the sample, W
AX_NSAT = 8  # samples saturated
AX_PEAK_FRAC = 9  # largest |T| / T_max
AX_ENERGY = 10  # shaft energy so far, J
AX_PEAK_POWER = 11  # W
N_AX = 12
# after them, each lane's warm start of the two allocations (``allocate_lane``'s ``warm``):
# the static allocation's 1 + 2 n rows from N_AX, then the held angles' 1 + 2 n_a rows


def ax_rows(n: int, n_a: int) -> int:
    """Rows of ``AX`` for a layout of ``n`` allocation variables whose angle pack has ``n_a``:
    :data:`N_AX`, then the two allocations' warm starts."""
    return N_AX + (1 + 2 * n) + (1 + 2 * n_a)


#: Columns of the log before the per-actuator ones (:data:`ACTUATOR_CHANNELS`).
N_LOG = len(ACTUATOR_CHANNELS)
TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _clip(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else (hi if value > hi else value)


@njit(cache=True, inline="always", error_model="numpy")
def act_init_lane(AS: FloatArray, AF: FloatArray, AX: FloatArray, n: int, act: Actuation) -> None:
    """Lane ``n`` at ``t = 0``: the propellers idle (``T = 0``) at the centre of their angle
    range (a fixed one at its angle), the fins at zero, the metrics at zero."""
    pack = act.pack
    for i in range(act.prop.shape[1]):
        for q in range(N_AS):
            AS[q, i, n] = 0.0
        AS[AS_A, i, n] = pack.act_centre[i]
        AS[AS_AC, i, n] = pack.act_centre[i]
        AS[AS_AS, i, n] = pack.act_centre[i]
    for j in range(act.fin.shape[1]):
        AF[AF_DELTA, j, n] = 0.0
        AF[AF_FORCE, j, n] = 0.0
    for q in range(AX.shape[0]):
        AX[q, n] = 0.0
    if AX.shape[0] > N_AX:  # no warm start yet (a working set of size -1)
        AX[N_AX, n] = -1.0
        AX[N_AX + 1 + 2 * pack.B.shape[1], n] = -1.0


@njit(cache=True, inline="always", error_model="numpy")
def _put_tau(
    W: FloatArray, L: int, n: int, X: float, Y: float, N: float, fin: FloatArray, AF: FloatArray
) -> None:
    """Lane ``n``'s ``tau``: the propellers' sums ``X, Y, N`` plus the fins' held side
    forces (their moments about the centre at their arms ``fin[0]``)."""
    for j in range(fin.shape[1]):
        F = AF[AF_FORCE, j, n]
        Y += F
        N += fin[0, j] * F
    W[TAU * L + n] = X
    W[(TAU + 1) * L + n] = Y
    W[(TAU + 2) * L + n] = N


@njit(cache=True, inline="always", error_model="numpy")
def act_force_lanes(
    W: FloatArray, L: int, act: Actuation, AS: FloatArray, AF: FloatArray, t_row: int, a_row: int
) -> None:
    """The body force the actuators deliver, into every lane's ``tau``.

    From the propellers' thrust ``AS[t_row]`` and angle ``AS[a_row]`` (the states, or an
    RK4 stage's values) and the fins' held side forces.
    """
    prop = act.prop
    fin = act.fin
    n_prop = prop.shape[1]
    for n in range(L):
        X = 0.0
        Y = 0.0
        N = 0.0
        for i in range(n_prop):
            T = AS[t_row, i, n]
            a = AS[a_row, i, n]
            f_x = T * math.cos(a)
            f_y = T * math.sin(a)
            X += f_x
            Y += f_y
            N += prop[0, i] * f_y - prop[1, i] * f_x
        _put_tau(W, L, n, X, Y, N, fin, AF)


@borrowed("numpy")
def act_sample_lanes(
    W: FloatArray,
    L: int,
    k: int,
    dt: float,
    rho: float,
    act: Actuation,
    scratch: ActuatorScratch,
    AS: FloatArray,
    AF: FloatArray,
    AX: FloatArray,
) -> None:
    """The actuators at sample ``k``, after the law's force and the wind at the sample.

    For every lane: the demand ``tau`` is kept (``AX_DEM``) and allocated at the dynamic
    pressure of the sample's airspeed, rate-aware (:mod:`stratoship.actuators.allocation`:
    the static allocation commands the swivels, and the thrusts and fins are allocated at
    the angles predicted over the sample); the commands are held over the step; ``tau`` becomes
    the force the actuators deliver from their states; the total shaft power at the hubs'
    advance speeds (:mod:`stratoship.actuators.power`) and the online metrics (samples
    saturated, peak thrust fraction, energy by the trapezoidal rule, peak power) are
    updated.

    Compiled on its own, once per sample, without numba's reference counting
    (``_nrt=False``: nothing here allocates), and so is the allocation it calls. Inlined in
    the core, every array taken from ``act`` and ``scratch`` and passed on to the allocation
    was incremented and decremented atomically at every lane's call: about 40 of them, half
    of a 24 h run's time.
    """
    pack = act.pack
    apack = scratch.apack
    dyn = act.dyn
    prop = act.prop
    fin = act.fin
    n_prop = prop.shape[1]
    n_fin = fin.shape[1]
    out_thrust = scratch.thrust
    out_angle = scratch.angle
    out_delta = scratch.delta
    out_tau = scratch.tau
    alpha_prev = scratch.alpha_prev
    w0 = N_AX
    w1 = w0 + 1 + 2 * pack.B.shape[1]
    warm = AX[w0:w1]
    awarm = AX[w1 : w1 + 1 + 2 * apack.B.shape[1]]
    for n in range(L):
        d_x = W[TAU * L + n]
        d_y = W[(TAU + 1) * L + n]
        d_n = W[(TAU + 2) * L + n]
        airspeed = W[AIRSPEED * L + n]
        Q = 0.5 * rho * airspeed * airspeed
        # 1. the static allocation: where the angles should go (a full swivel's angle is
        # continuous; the allocation reads it in [-pi, pi] and it turns the short way)
        for i in range(n_prop):
            a = AS[AS_A, i, n]
            if pack.act_full[i] == 1:
                a = a - TWO_PI * np.round(a / TWO_PI)
            alpha_prev[i] = a
        allocate_lane(pack, scratch.ws, Q, d_x, d_y, d_n, alpha_prev, scratch.f,
                      out_thrust, out_angle, out_delta, out_tau, n_fin == 0, warm, n)  # fmt: skip
        # 2. the thrusts at the angles the propellers will have over the sample
        for i in range(n_prop):
            a = AS[AS_A, i, n]
            if pack.act_full[i] == 1:
                d = out_angle[i] - a
                cmd = a + (d - TWO_PI * np.round(d / TWO_PI))
            else:
                cmd = _clip(out_angle[i], dyn.alpha_min[i], dyn.alpha_max[i])
            AS[AS_AC, i, n] = cmd
            held = 0.5 * (a + lag_rate_step_scalar(a, cmd, dt, dyn.tau_alpha[i], dyn.slew[i]))
            alpha_prev[i] = held
            j = apack.act_var[i]
            c_a = math.cos(held)
            s_a = math.sin(held)
            apack.B[0, j] = c_a
            apack.B[1, j] = s_a
            apack.B[2, j] = prop[0, i] * s_a - prop[1, i] * c_a
            apack.act_centre[i] = held
        status = allocate_lane(apack, scratch.aws, Q, d_x, d_y, d_n, alpha_prev, scratch.af,
                               out_thrust, out_angle, out_delta, out_tau, False, awarm,
                               n)  # fmt: skip
        for i in range(n_prop):
            AS[AS_TC, i, n] = _clip(out_thrust[i], dyn.T_min[i], dyn.T_max[i])
        for j in range(n_fin):
            AF[AF_DELTA, j, n] = out_delta[j]
            AF[AF_FORCE, j, n] = Q * fin[1, j] * out_delta[j]
        AX[AX_DEM, n] = d_x
        AX[AX_DEM + 1, n] = d_y
        AX[AX_DEM + 2, n] = d_n
        AX[AX_RES, n] = d_x - out_tau[0]
        AX[AX_RES + 1, n] = d_y - out_tau[1]
        AX[AX_RES + 2, n] = d_n - out_tau[2]
        saturated = 1.0 if status != 0 else 0.0
        AX[AX_SAT, n] = saturated
        AX[AX_NSAT, n] += saturated
        # the power at the sample: the hubs' air-relative velocity along their axes
        c = W[C * L + n]
        s = W[S * L + n]
        w_x = W[WIND_NOW * L + n]
        w_y = W[(WIND_NOW + 1) * L + n]
        u_r = W[U * L + n] - (c * w_x + s * w_y)
        v_r = W[V * L + n] - (-s * w_x + c * w_y)
        r = W[R * L + n]
        P = 0.0
        peak = AX[AX_PEAK_FRAC, n]
        # with the force the propellers deliver from their states (act_force_lanes' sums,
        # in its order, sharing the angles' cos and sin)
        X = 0.0
        Y = 0.0
        N = 0.0
        for i in range(n_prop):
            T = AS[AS_T, i, n]
            a = AS[AS_A, i, n]
            c_a = math.cos(a)
            s_a = math.sin(a)
            V_a = (u_r - prop[1, i] * r) * c_a + (v_r + prop[0, i] * r) * s_a
            P += ideal_power_scalar(T, V_a, rho, prop[2, i]) / prop[3, i]
            frac = abs(T) / dyn.T_max[i]
            peak = frac if frac > peak else peak
            f_x = T * c_a
            f_y = T * s_a
            X += f_x
            Y += f_y
            N += prop[0, i] * f_y - prop[1, i] * f_x
        _put_tau(W, L, n, X, Y, N, fin, AF)
        AX[AX_PEAK_FRAC, n] = peak
        if k > 0:
            AX[AX_ENERGY, n] += 0.5 * (AX[AX_POWER, n] + P) * dt
        AX[AX_POWER, n] = P
        AX[AX_PEAK_POWER, n] = P if AX[AX_PEAK_POWER, n] < P else AX[AX_PEAK_POWER, n]


@njit(cache=True, inline="always", error_model="numpy")
def act_rk4_lanes(
    L: int, act: Actuation, AS: FloatArray, weight: float, first: bool, h_next: float
) -> None:
    """One RK4 stage of the actuator states (A1)-(A2), with the plant's.

    The derivative at the stage's values (the step's first stage: the states, copied there
    by :func:`act_copy_states`); ``first``: the sums start with it, else they add ``weight``
    times it; ``h_next > 0``: the next stage's values ``state + h_next * derivative``.
    """
    dyn = act.dyn
    for i in range(act.prop.shape[1]):
        tau_T = dyn.tau_T[i]
        rate = dyn.rate[i]
        tau_a = dyn.tau_alpha[i]
        slew = dyn.slew[i]
        for n in range(L):
            dT = _clip((AS[AS_TC, i, n] - AS[AS_TS, i, n]) / tau_T, -rate, rate)
            dA = _clip((AS[AS_AC, i, n] - AS[AS_AS, i, n]) / tau_a, -slew, slew)
            if first:
                AS[AS_TK, i, n] = dT
                AS[AS_AK, i, n] = dA
            else:
                AS[AS_TK, i, n] += weight * dT
                AS[AS_AK, i, n] += weight * dA
            if h_next > 0.0:
                AS[AS_TS, i, n] = AS[AS_T, i, n] + h_next * dT
                AS[AS_AS, i, n] = AS[AS_A, i, n] + h_next * dA


@njit(cache=True, inline="always", error_model="numpy")
def act_copy_states(L: int, act: Actuation, AS: FloatArray) -> None:
    """The RK4 step's first stage is the actuator states themselves: ``AS_TS, AS_AS = AS_T,
    AS_A`` (every stage then reads the stage rows, at constant places)."""
    for i in range(act.prop.shape[1]):
        for n in range(L):
            AS[AS_TS, i, n] = AS[AS_T, i, n]
            AS[AS_AS, i, n] = AS[AS_A, i, n]


@njit(cache=True, inline="always", error_model="numpy")
def act_advance_lanes(L: int, act: Actuation, AS: FloatArray, w: float) -> None:
    """The RK4 step's end for the actuator states: ``state += w sums``, within the limits."""
    dyn = act.dyn
    for i in range(act.prop.shape[1]):
        for n in range(L):
            AS[AS_T, i, n] = _clip(AS[AS_T, i, n] + w * AS[AS_TK, i, n], dyn.T_min[i],
                                   dyn.T_max[i])  # fmt: skip
            AS[AS_A, i, n] = _clip(AS[AS_A, i, n] + w * AS[AS_AK, i, n], dyn.alpha_min[i],
                                   dyn.alpha_max[i])  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def act_log_lane(
    act: Actuation, AS: FloatArray, AF: FloatArray, AX: FloatArray, n: int, traj: FloatArray,
    slot: int, row_i: int, col: int,
) -> None:  # fmt: skip
    """Lane ``n``'s actuator channels (:func:`stratoship.engine.config.actuator_channels`)
    into ``traj[slot, row_i, col:]``."""
    for q in range(3):
        traj[slot, row_i, col + q] = AX[AX_DEM + q, n]
        traj[slot, row_i, col + 3 + q] = AX[AX_RES + q, n]
    traj[slot, row_i, col + 6] = AX[AX_SAT, n]
    traj[slot, row_i, col + 7] = AX[AX_POWER, n]
    c = col + N_LOG
    for i in range(act.prop.shape[1]):
        traj[slot, row_i, c] = AS[AS_TC, i, n]
        traj[slot, row_i, c + 1] = AS[AS_T, i, n]
        traj[slot, row_i, c + 2] = AS[AS_AC, i, n]
        traj[slot, row_i, c + 3] = AS[AS_A, i, n]
        c += 4
    for j in range(act.fin.shape[1]):
        traj[slot, row_i, c] = AF[AF_DELTA, j, n]
        c += 1


@njit(cache=True, inline="always", error_model="numpy")
def act_finish_lane(AX: FloatArray, n: int, run: int, k_end: int, dt: float,
                    out: FloatArray) -> None:  # fmt: skip
    """Lane ``n``'s actuator metrics as run ``run``'s (``k_end`` samples simulated):
    :data:`stratoship.engine.config.ACTUATOR_METRICS` into ``out[run]``."""
    t_run = (k_end - 1) * dt
    energy = AX[AX_ENERGY, n]
    out[run, 0] = AX[AX_NSAT, n] / k_end
    out[run, 1] = AX[AX_PEAK_FRAC, n]
    out[run, 2] = energy / J_PER_KWH
    out[run, 3] = energy / t_run * DAY_S / J_PER_KWH if t_run > 0.0 else np.nan
    out[run, 4] = AX[AX_PEAK_POWER, n] / 1000.0
