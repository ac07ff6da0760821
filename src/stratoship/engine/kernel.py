"""The closed loop, written once and compiled once: the core every law's runs go through.

The core is compiled once per lane count and kind (full, or lean: without the wind's and
the actuators' code, :func:`stratoship.engine.codegen.core_text`) and shared by every
control law: the law enters as four compiled functions passed as first-class function
values (``law_init``, ``law_command``, ``law_update``, ``law_park``, numba
``FunctionType``), called once per sample for the whole lane group (``law_update`` only for
a law that ``updates``). A new law, the user's own included, compiles only its own code
(:mod:`stratoship.engine.codegen`).

Per run and per controller sample ``t_k = k dt``, k = 0..n:

1. the controller reads the exact state (eta, nu) and the reference eta_d(t_k); the law
   computes its sliding variable s and its acceleration command a (:mod:`stratoship.control`),
   the core adds the feed-forward eta_d_ddot, maps a to the body force tau through the
   controller's nominal model and clips it to the actuator limits; the law updates its
   state;
2. the row of logged signals and the online metrics are updated;
3. if k < n, the plant (1)-(2) is integrated over [t_k, t_k + dt] by ``substeps`` classic
   RK4 steps with tau held (zero-order hold); the disturbance is evaluated at the stage
   times.

A group's state lives in arrays the caller owns (the work array ``W``, the law's state
``S``, the flags ``G``), so a batch can be advanced in pieces (samples ``k0 .. k1``) and
continued with the bits of one uninterrupted run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.control.base import MAP_FORCE, MAP_ZERO
from stratoship.engine.actuator_lanes import (
    AS_AS,
    AS_TS,
    act_advance_lanes,
    act_copy_states,
    act_finish_lane,
    act_force_lanes,
    act_init_lane,
    act_log_lane,
    act_rk4_lanes,
    act_sample_lanes,
)
from stratoship.engine.config import (
    CHANNELS,
    STATION_RADII,
    Actuation,
    ActuatorScratch,
    Grid,
    Model,
    Signals,
)
from stratoship.engine.lanes import (
    accumulate_lanes,
    advance_lanes,
    copy_lanes,
    derivative_lanes,
    errors_lanes,
    feed_forward_lanes,
    finish_lane,
    force_lanes,
    init_lane,
    keep_previous_lanes,
    log_lane,
    metrics_lanes,
    park_lane,
    stage_lanes,
    status_lanes,
)
from stratoship.engine.layout import CODE, K1, SP, ST, TAU, D, U, X
from stratoship.engine.layout import C as COS
from stratoship.engine.layout import S as SIN
from stratoship.engine.wind_lanes import field_lanes, vane_lanes, wind_sample_lanes
from stratoship.model.aero import AERO_DEFAULT  # noqa: F401  (the lean core's aero_kind)
from stratoship.model.airship import mass_matrix

__all__ = [
    "read_states",
    "run_groups_serial",
    "stepper_command",
    "stepper_init",
    "write_law_state",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
LawFunction = Any  # a numba FunctionType value (see stratoship.engine.codegen)
LawState = tuple[FloatArray, ...]  # N_STATE_ARRAYS arrays (vectors, tables or states)

# A group's flags G (int64, L + 3): G[n] = 1 while lane n runs, then at L + these:
_G_N_ALIVE = 0
_G_ROW = 1
_G_NEXT_ROW = 2


@njit(cache=True, nogil=True, error_model="numpy")
def run_groups_serial(
    lanes: tuple[int, ...],
    groups: IntArray,
    k0: int,
    k1: int,
    x0: FloatArray,
    eta_d: FloatArray,
    plant: FloatArray,
    model: Model,
    signals: Signals,
    grid: Grid,
    mapping: int,
    updates: bool,
    law_init: LawFunction,
    law_command: LawFunction,
    law_update: LawFunction,
    law_park: LawFunction,
    V: LawState,
    T: LawState,
    W_all: FloatArray,
    S_all: LawState,
    G_all: IntArray,
    slots: IntArray,
    traj: FloatArray,
    met: FloatArray,
    status: npt.NDArray[np.int8],
    steps: IntArray,
    act: Actuation,
    scratch: ActuatorScratch,
    AS_all: FloatArray,
    AF_all: FloatArray,
    AX_all: FloatArray,
    act_met: FloatArray,
) -> None:
    """Advance every group of runs of ``groups`` on this thread, without the GIL, over
    samples ``k0 .. k1``.

    ``groups`` (n_groups, L) holds the runs of each group, one per lane
    (``L = len(lanes)``); ``W_all`` (n_groups, width L), ``S_all`` (the law's state arrays,
    each (n_groups, rows, L)) and ``G_all`` (n_groups, L + 3) their state, ``AS_all``,
    ``AF_all``, ``AX_all`` (n_groups, ...) their actuators' (placeholders without
    actuators); ``scratch`` is this thread's allocation workspace. A batch spreads slices of
    its groups over a pool of threads (:mod:`stratoship.engine.batch`), each calling this.

    Samples ``k0 .. k1 - 1`` are simulated in full (controller, log, the step to the next
    sample); at ``k1 = n_steps`` the last sample is logged too and the runs are finished.
    ``k0 = 0`` starts the groups. Each run's outputs (its rows of ``met``, ``status``,
    ``steps`` and, where ``slots[run] >= 0``, of ``traj[slots[run]]``) are those of the run
    alone, bit for bit, however the horizon is cut into pieces.

    With actuators (``act.on``; :mod:`stratoship.engine.actuator_lanes`) the law's force is
    allocated at each sample, the actuator states ``AS_all`` (and the fins' ``AF_all``,
    the lanes' ``AX_all``) are carried by the RK4 with the airship, the plant feels the
    force they deliver, ``traj`` has the actuator channels after :data:`CHANNELS` and each
    run's actuator metrics go to ``act_met``. Without, these are not touched.

    One function, the loop over the groups around a group's steps: a group's steps in a
    function of their own were compiled twice (alone, then again as part of this one when
    numba linked them in: 8 s of LLVM on 2 cores), and numba cannot inline a call of more
    than 30 arguments.
    """
    # ---- the switches a generated core fixes (stratoship.engine.codegen): its lane count,
    # and in a lean core (no wind, no actuators, the default aerodynamics) the next five are
    # constants, so that numba leaves out the code behind them; one line each, as codegen
    # finds them
    L = len(lanes)
    wind_on = signals.wind_on
    turb_on = signals.turb_on
    field_on = signals.field_on
    act_on = act.on
    aero_kind = model.aero_kind
    # ----
    dt = grid.dt
    n_steps = grid.n_steps
    substeps = grid.substeps
    every = grid.every
    dist_tab = signals.dist_tab
    ref_tab = signals.ref_tab
    tracking = signals.tracking
    wind_tab = signals.wind_tab
    wind_full = signals.wind_full
    turb_par = signals.turb_par
    turb_every = signals.turb_every if turb_on else 1
    wind_keys = signals.wind_keys
    turb_rate = 1.0 / (turb_every * dt) if turb_on else 0.0
    fields = signals.fields
    field_grid = signals.field_grid
    station = signals.station
    vane_gain = signals.vane_gain
    vane_min = signals.vane_min
    vane_on = vane_gain > 0.0
    rho = model.rho
    aero_c = model.aero_c
    aero_table = model.aero_table
    p_hat = model.p_hat
    tau_max = model.tau_max
    M_hat = mass_matrix(p_hat)  # the controller's model
    K23_hat = p_hat[8] ** (2.0 / 3.0)
    h = dt / substeps
    tol = (grid.pos_tol, grid.pos_tol, grid.yaw_tol)
    # a law that gives the force itself (or none) takes no feed-forward acceleration
    feed_forward = tracking and mapping != MAP_FORCE and mapping != MAP_ZERO
    act_col = len(CHANNELS)  # where the actuator channels start in a row of the log
    p2 = np.empty(10)  # one lane's P-square markers at a time (not W: see p_square_update)
    ref0 = np.empty(3)  # a run's reference at t = 0, what its law's init sees
    for i_group in range(groups.shape[0]):  # the groups one after the other
        runs = groups[i_group]
        S = (S_all[0][i_group], S_all[1][i_group], S_all[2][i_group], S_all[3][i_group])
        G = G_all[i_group]
        W = W_all[i_group].copy()  # a local array: LLVM knows it aliases nothing
        AS = AS_all[i_group].copy()
        AF = AF_all[i_group].copy()
        AX = AX_all[i_group].copy()

        if k0 == 0:
            for n in range(L):
                run = runs[n]
                init_lane(W, L, n, x0[run], plant[run], eta_d[run])
                for i in range(3):
                    ref0[i] = ref_tab[0, i] + eta_d[run, i] if tracking else eta_d[run, i]
                law_init(lanes, W, n, V, T, S, x0[run], ref0)
                if act_on:
                    act_init_lane(AS, AF, AX, n, act)
                G[n] = 1
            G[L + _G_N_ALIVE] = L
            G[L + _G_ROW] = 0
            G[L + _G_NEXT_ROW] = 0 if every > 0 else -1  # a counter, not k % every
        k_last = n_steps if k1 >= n_steps else k1 - 1
        k = k0
        while G[L + _G_N_ALIVE] > 0 and k <= k_last:
            t = k * dt
            # ---- controller: errors, the law's command, feed-forward, force, the law's update
            errors_lanes(W, L, tracking, ref_tab, k if tracking else 0)
            law_command(lanes, W, k, t, dt, V, T, S)
            feed_forward_lanes(W, L, feed_forward)
            force_lanes(W, L, mapping, M_hat, p_hat, K23_hat, rho, aero_kind, aero_c, aero_table,
                        tau_max)  # fmt: skip
            if updates:  # a call per sample saved for the laws without an update
                law_update(lanes, W, k, dt, V, T, S)
            keep_previous_lanes(W, L)
            # ---- the wind at the sample; a turbulence sample where one is due
            g0 = 2 * k * substeps
            w_row = g0 if wind_full else 0
            if field_on:
                field_lanes(W, L, runs, t, X, U, wind_tab[w_row, 0], wind_tab[w_row, 1], fields,
                            field_grid)  # fmt: skip
            wind_sample_lanes(W, L, runs, k, dt, n_steps, wind_on, wind_tab[w_row, 0],
                              wind_tab[w_row, 1], field_on, turb_on, turb_par, turb_every,
                              wind_keys)  # fmt: skip
            if vane_on:  # a weathervaning watch circle: the heading of the next sample
                vane_lanes(W, L, k, vane_gain, vane_min)
            # where the step starts in its turbulence interval (0 without turbulence)
            phase = (k % turb_every) / turb_every if turb_on else 0.0
            # ---- actuators: the demand allocated; tau becomes the force they deliver
            if act_on:
                act_sample_lanes(W, L, k, dt, rho, act, scratch, AS, AF, AX)
            # ---- first RK4 stage, shared with the log of the true f = eta_ddot - a
            derivative_lanes(W, L, U, dist_tab[g0, 0], dist_tab[g0, 1], dist_tab[g0, 2], rho,
                             wind_tab, w_row, wind_on, field_on, phase, turb_rate, aero_kind,
                             aero_c, aero_table, K1)  # fmt: skip
            # ---- online metrics
            metrics_lanes(W, L, k, t, n_steps, dt, tol, STATION_RADII, station, p2)
            # ---- log
            if k == G[L + _G_NEXT_ROW]:  # every > 0: the kept samples k = 0, every, 2 every, ...
                row_i = G[L + _G_ROW]
                for n in range(L):
                    slot = slots[runs[n]]
                    if G[n] != 0 and slot >= 0:
                        log_lane(W, L, n, traj, slot, row_i)
                        if act_on:
                            act_log_lane(act, AS, AF, AX, n, traj, slot, row_i, act_col)
                G[L + _G_ROW] = row_i + 1
                G[L + _G_NEXT_ROW] += every
            if k < n_steps:
                # ---- plant: RK4 over [t, t + dt] with tau held; tau_d at the stage times
                for sub in range(substeps):
                    g = 2 * (k * substeps + sub)  # tau_d rows: g the step's start, g + 1 its middle
                    # the four stages at one call site each (the code of one stage, not four):
                    # k1 at the step's start (the first step's is the derivative at the sample,
                    # already computed), k2 and k3 at its middle, k4 at its end. Every stage
                    # reads its state from the stage's block and its derivative from D (k1's
                    # copied there): blocks at constant places, so that the loops vectorise
                    for j in range(4):
                        if j == 0 and sub == 0:
                            copy_lanes(W, L, K1, D, 6)
                        elif j == 0:  # the stage is the state itself
                            copy_lanes(W, L, U, ST, 5)  # u, v, r, cos psi, sin psi
                            copy_lanes(W, L, X, SP, 2)
                        if j == 0 and act_on:
                            act_copy_states(L, act, AS)
                        if j > 0 or sub > 0:
                            row = g if j == 0 else (g + 1 if j < 3 else g + 2)
                            frac = sub if j == 0 else (sub + 0.5 if j < 3 else sub + 1.0)
                            theta = phase + frac / (substeps * turb_every) if turb_on else 0.0
                            w_row = row if wind_full else 0
                            if field_on:
                                field_lanes(W, L, runs, t + frac * h, SP, ST, wind_tab[w_row, 0],
                                            wind_tab[w_row, 1], fields, field_grid)  # fmt: skip
                            if act_on:
                                act_force_lanes(W, L, act, AS, AF, AS_TS, AS_AS)
                            derivative_lanes(W, L, ST, dist_tab[row, 0], dist_tab[row, 1],
                                             dist_tab[row, 2], rho, wind_tab, w_row, wind_on,
                                             field_on, theta, turb_rate, aero_kind, aero_c,
                                             aero_table, D)  # fmt: skip
                        accumulate_lanes(W, L, D, 2.0 if j == 1 or j == 2 else 1.0, j == 0)
                        h_next = h if j == 2 else (0.0 if j == 3 else 0.5 * h)
                        if j < 3:
                            stage_lanes(W, L, D, h_next)
                        if act_on:
                            act_rk4_lanes(L, act, AS, 2.0 if j == 1 or j == 2 else 1.0, j == 0,
                                          h_next)  # fmt: skip
                    advance_lanes(W, L, h / 6.0)
                    if act_on:
                        act_advance_lanes(L, act, AS, h / 6.0)
            # ---- status: a run that fails stops here, its lane idles at a safe state; at
            # the horizon's end every run still flying is done (one call site for both)
            ending = k == n_steps
            if ending or status_lanes(W, L, grid.max_speed, grid.max_yaw_rate) > 0:
                k_end = n_steps + 1 if ending else k + 1
                for n in range(L):
                    code = 0 if ending else int(W[CODE * L + n])
                    if G[n] == 0 or (code == 0 and not ending):
                        continue
                    G[n] = 0
                    G[L + _G_N_ALIVE] -= 1
                    finish_lane(W, L, n, runs[n], slots[runs[n]], code, k_end, dt, n_steps,
                                every, traj, met, status, steps)  # fmt: skip
                    if act_on:
                        act_finish_lane(AX, n, runs[n], k_end, dt, act_met)
                    if not ending:
                        park_lane(W, L, n)
                        law_park(lanes, W, n, V, T, S)
            if ending:
                break
            k += 1

        # element by element: a slice assignment would compile numba's shape-mismatch
        # message (its string formatting, 2.4 s of the first use)
        for i in range(W.shape[0]):
            W_all[i_group, i] = W[i]
        if act_on:
            for dst, src in ((AS_all[i_group], AS), (AF_all[i_group], AF)):
                dst_flat, src_flat = dst.reshape(dst.size), src.reshape(src.size)
                for i in range(src_flat.shape[0]):
                    dst_flat[i] = src_flat[i]
            AX_dst, AX_src = AX_all[i_group].reshape(AX.size), AX.reshape(AX.size)
            for i in range(AX_src.shape[0]):
                AX_dst[i] = AX_src[i]


@njit(cache=True, error_model="numpy")
def stepper_init(
    lanes: tuple[int, ...], x0: FloatArray, p: FloatArray, eta_d: FloatArray,
    ref0: FloatArray, law_init: LawFunction, V: LawState, T: LawState, W: FloatArray,
    S: LawState,
) -> None:  # fmt: skip
    """Start a controller of one lane (``lanes = (0,)``): its law's state at t = 0.

    ``eta_d`` is the lane's target (a fixed one) or offset (a moving reference), ``ref0``
    the reference at t = 0, as :func:`run_groups_serial` gives them.
    """
    init_lane(W, 1, 0, x0, p, eta_d)
    law_init(lanes, W, 0, V, T, S, x0, ref0)


@njit(cache=True, inline="always", error_model="numpy")
def stepper_command(
    lanes: tuple[int, ...], k: int, t: float, x: FloatArray, carried: bool, ref_tab: FloatArray,
    p_hat: FloatArray, rho: float, aero_kind: int, aero_c: FloatArray, aero_table: FloatArray,
    tau_max: FloatArray, tracking: bool, dt: float, mapping: int, law_command: LawFunction,
    law_update: LawFunction, V: LawState, T: LawState, W: FloatArray, S: LawState,
    tau: FloatArray,
) -> None:  # fmt: skip
    """The controller of one lane at sample ``k``, time ``t``, state ``x``: tau into ``tau``.

    ``x`` (8) is ``[x, y, psi, u, v, r, cos psi, sin psi]``; with ``carried`` the last two
    are the heading's cos and sin as the engine carries them from step to step
    (:meth:`stratoship.engine.Batch.states`), and the force is the engine's, bit for bit;
    without, they are computed from ``psi`` here (the same force to their rounding). The
    controller phase of :func:`run_groups_serial`; ``ref_tab[0]`` is the moving reference at
    ``t``. Inlined into each law's own stepper (:mod:`stratoship.engine.codegen`), which
    passes the law's functions directly: a call from Python then unboxes no function values.
    """
    for j in range(6):
        W[X + j] = x[j]
    W[COS] = x[6] if carried else math.cos(x[2])
    W[SIN] = x[7] if carried else math.sin(x[2])
    M_hat = mass_matrix(p_hat)
    K23_hat = p_hat[8] ** (2.0 / 3.0)
    errors_lanes(W, 1, tracking, ref_tab, 0)
    law_command(lanes, W, k, t, dt, V, T, S)
    feed_forward_lanes(W, 1, tracking and mapping != MAP_FORCE and mapping != MAP_ZERO)
    force_lanes(W, 1, mapping, M_hat, p_hat, K23_hat, rho, aero_kind, aero_c, aero_table,
                tau_max)  # fmt: skip
    law_update(lanes, W, k, dt, V, T, S)
    keep_previous_lanes(W, 1)
    for i in range(3):
        tau[i] = W[TAU + i]


@njit(cache=True, nogil=True)
def read_states(
    lanes: tuple[int, ...], groups: IntArray, W_all: FloatArray, G_all: IntArray,
    started: bool, done: bool, x0: FloatArray, status: npt.NDArray[np.int8],
    out: FloatArray, ok: npt.NDArray[np.bool_],
) -> None:  # fmt: skip
    """Each run's state as the engine holds it, into ``out[run]`` (8), and whether it runs.

    ``out[run] = [x, y, psi, u, v, r, cos psi, sin psi]``: the cos and sin the engine carries
    (before the first sample, ``not started``: the initial state, cos and sin computed as
    the engine's start computes them). ``ok[run]`` is false once the run has failed (its lane
    then idles, parked on its target; its status is written).
    """
    L = len(lanes)
    for g in range(groups.shape[0]):
        W = W_all[g]
        for n in range(L):
            run = groups[g, n]
            if not started:
                for j in range(6):
                    out[run, j] = x0[run, j]
                out[run, 6] = math.cos(x0[run, 2])
                out[run, 7] = math.sin(x0[run, 2])
                ok[run] = True
                continue
            for j in range(6):
                out[run, j] = W[(X + j) * L + n]
            out[run, 6] = W[COS * L + n]
            out[run, 7] = W[SIN * L + n]
            ok[run] = G_all[g, n] != 0 if not done else status[run] == 0


@njit(cache=True, nogil=True)
def write_law_state(
    lanes: tuple[int, ...], groups: IntArray, S_j: FloatArray, values: FloatArray
) -> None:
    """``S_j[g, i, n] = values[run, i]`` for every run ``groups[g, n]``: a law's state block
    written from outside (the force of :class:`stratoship.control.external.External`)."""
    L = len(lanes)
    rows = min(values.shape[1], S_j.shape[1])
    for g in range(groups.shape[0]):
        for n in range(L):
            run = groups[g, n]
            for i in range(rows):
                S_j[g, i, n] = values[run, i]


def compile_callees() -> None:
    """Compile (or load from the cache) the functions the core calls out of line, for the
    argument types it passes them: ``mass_matrix`` and ``mass_matrix_inverse`` (an airship's
    parameters, a C array of float64) and ``p_square_update`` (the markers, a sample index,
    an excursion).

    The core's compile types these calls some seconds in and compiles them there, on its
    own critical path (2.4 s of a 25 s first use on 2 cores); the compile helper of a first
    use (:mod:`stratoship.engine.precompile`) calls this first, on its other core, so that
    the core finds them in the cache. tests/test_first_use.py checks that the first use's
    cache holds each in this one signature only (a core that passed other types would have
    compiled a second).
    """
    from numba import types

    from stratoship.engine.lanes import p_square_update
    from stratoship.model.airship import mass_matrix_inverse

    vector = types.Array(types.float64, 1, "C")
    mass_matrix.compile((vector,))
    mass_matrix_inverse.compile((vector,))
    p_square_update.compile((vector, types.int64, types.float64))
