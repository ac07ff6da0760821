"""Design probe: an FLS-FTSMC step for L runs in lockstep (lanes), what the next engine could be.

Run: ``python benchmarks/probe_lanes.py``. Not the engine, and not a benchmark of it: a
representative closed loop (the yang2019 FLS-FTSMC law with its eight-rule basis, the NTSMC
surface with its ``pow``, the RK4 plant with the default aerodynamics) written with the runs
innermost ("lanes") in one flat work array, so LLVM vectorises the loops over runs. No
metrics, logging or status, so its figures are a floor. It prints, for L = 1, 16 and 64
lanes, with and without fused multiply-add contraction, and with the lane count compiled
in as a constant or read at run time (one kernel for every L):

* the cost per run-step on one core, beside the engine's own (a serial 64-run batch);
* whether lanes 0-7 of a 16-lane run are bit-identical to the same run alone (L = 1), the
  engine's determinism contract (a run's result must not depend on the batch).

Measured on the 2-core development VM (docs/campaigns.md): 80-107 ns per run-step at 16-64
lanes against the engine's 242 ns. With the lane count compiled in, a run is bit-identical
across lane counts only without contraction (LLVM contracts the scalar and the vector code
differently); read at run time it is bit-identical, but one lane costs 2.5x the engine.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

from stratoship.numerics import exp_nonpositive

LANES = int(os.environ.get("PROBE_LANES", "1"))
_FASTMATH = {"contract"} if os.environ.get("PROBE_CONTRACT", "1") == "1" else set()
#: read the lane count from the work array at run time (one compiled kernel for every L)
#: instead of compiling it in as a constant
_RUNTIME = os.environ.get("PROBE_RUNTIME_LANES", "0") == "1"


M = 8  # rules
NZ = 15
# offsets of the variables in the flat work array W (each a block of L lanes)
(
    X,
    Y,
    PSI,
    U,
    V,
    R,
    C,
    S,
    EX,
    EY,
    EP,
    EDX,
    EDY,
    EDP,
    EDXP,
    EDYP,
    EDPP,
    SX,
    SY,
    SP,
    AX,
    AY,
    AP,
    TU,
    TV,
    TR,
    K1U,
    K1V,
    K1R,
    K1X,
    K1Y,
    K1P,
    UU,
    VV,
    RR,
    CC,
    SS,
    DU,
    DV,
    DR,
    DX,
    DY,
    DP,
    ACCX,
    ACCY,
    ACCP,
    ACCU,
    ACCV,
    ACCR,
    TOT,
    GMAX,
    NRM,
    FX,
    FY,
    FP,
    YQ,
) = range(56)
NV = 56
Z0 = NV  # z block: NZ * L
G0 = Z0 + NZ  # logits: M * L
XI0 = G0 + M  # basis: M * L
TH0 = XI0 + M  # theta: 3 * M * L
NW = TH0 + 3 * M


@njit(fastmath=_FASTMATH, error_model="numpy")
def derivative(W, src_u, src_v, src_r, src_c, src_s, f, p):
    """Right-hand side for every lane: reads the stage state, writes DU.. DP."""
    L = W.shape[0] // NW if _RUNTIME else LANES
    m, m_u, m_v, x_G, y_G = p[0], p[1], p[2], p[5], p[6]
    m11, m12, m13, m21, m22, m23, m31, m32, m33 = (
        p[9],
        p[10],
        p[11],
        p[12],
        p[13],
        p[14],
        p[15],
        p[16],
        p[17],
    )
    kx, ky1, ky2, kn = p[18], p[19], p[20], p[21]
    for n in range(L):
        u = W[src_u * L + n]
        v = W[src_v * L + n]
        r = W[src_r * L + n]
        c = W[src_c * L + n]
        s = W[src_s * L + n]
        c_u = -m * v * r - m * x_G * r * r - m_v * v * r
        c_v = m * u * r - m * y_G * r * r + m_u * u * r
        c_r = m * x_G * u * r + m * y_G * v * r + (m_v - m_u) * u * v
        X_a = kx * u * u
        Y_a = ky1 * u * v + ky2 * v * abs(v)
        N_a = kn * u * v
        b_u = W[TU * L + n] + f[0] - (c_u - X_a)
        b_v = W[TV * L + n] + f[1] - (c_v - Y_a)
        b_r = W[TR * L + n] + f[2] - (c_r - N_a)
        W[DU * L + n] = m11 * b_u + m12 * b_v + m13 * b_r
        W[DV * L + n] = m21 * b_u + m22 * b_v + m23 * b_r
        W[DR * L + n] = m31 * b_u + m32 * b_v + m33 * b_r
        W[DX * L + n] = c * u - s * v
        W[DY * L + n] = s * u + c * v
        W[DP * L + n] = r


@njit(fastmath=_FASTMATH, error_model="numpy")
def stage_state(W, hh):
    """UU.. SS = state + hh * D (the next stage's input), rotating the heading."""
    L = W.shape[0] // NW if _RUNTIME else LANES
    for n in range(L):
        W[UU * L + n] = W[U * L + n] + hh * W[DU * L + n]
        W[VV * L + n] = W[V * L + n] + hh * W[DV * L + n]
        W[RR * L + n] = W[R * L + n] + hh * W[DR * L + n]
        d = hh * W[DP * L + n]
        d2 = d * d
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
        sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 / 5040.0)))
        c = W[C * L + n]
        s = W[S * L + n]
        W[CC * L + n] = c * cd - s * sd
        W[SS * L + n] = s * cd + c * sd


@njit(fastmath=_FASTMATH, error_model="numpy")
def accumulate(W, wgt, first):
    L = W.shape[0] // NW if _RUNTIME else LANES
    for n in range(L):
        if first:
            W[ACCX * L + n] = wgt * W[DX * L + n]
            W[ACCY * L + n] = wgt * W[DY * L + n]
            W[ACCP * L + n] = wgt * W[DP * L + n]
            W[ACCU * L + n] = wgt * W[DU * L + n]
            W[ACCV * L + n] = wgt * W[DV * L + n]
            W[ACCR * L + n] = wgt * W[DR * L + n]
        else:
            W[ACCX * L + n] += wgt * W[DX * L + n]
            W[ACCY * L + n] += wgt * W[DY * L + n]
            W[ACCP * L + n] += wgt * W[DP * L + n]
            W[ACCU * L + n] += wgt * W[DU * L + n]
            W[ACCV * L + n] += wgt * W[DV * L + n]
            W[ACCR * L + n] += wgt * W[DR * L + n]


@njit(fastmath=_FASTMATH, error_model="numpy")
def step(W, Cf, sc, p, eta_d, f, dt, inv_q, lam, kap, qp, g_w, b_w):
    L = W.shape[0] // NW if _RUNTIME else LANES
    # ---- controller
    for n in range(L):
        c = W[C * L + n]
        s = W[S * L + n]
        u = W[U * L + n]
        v = W[V * L + n]
        W[EX * L + n] = W[X * L + n] - eta_d[0]
        W[EY * L + n] = W[Y * L + n] - eta_d[1]
        W[EP * L + n] = W[PSI * L + n] - eta_d[2]
        W[EDX * L + n] = c * u - s * v
        W[EDY * L + n] = s * u + c * v
        W[EDP * L + n] = W[R * L + n]
    for i in range(3):  # NTSMC: the pow stays a scalar call
        for n in range(L):
            ed = W[(EDX + i) * L + n]
            y = abs(ed) ** inv_q
            W[(YQ) * L + n] = y
            ppq = math.copysign(y * y * y * y * y, ed)
            p2 = math.copysign(y, ed)
            sv = W[(EX + i) * L + n] + ppq / lam[i]
            W[(SX + i) * L + n] = sv
            sw = math.copysign(1.0, sv) if sv != 0.0 and sv == sv else sv * 0.0
            W[(AX + i) * L + n] = -qp * lam[i] * p2 - kap[i] * sw
    for n in range(L):  # FLS inputs
        for i in range(3):
            ed = W[(EDX + i) * L + n]
            W[(Z0 + i) * L + n] = W[(EX + i) * L + n] * sc[i]
            W[(Z0 + 3 + i) * L + n] = ed * sc[3 + i]
            W[(Z0 + 9 + i) * L + n] = ed * sc[9 + i]
            W[(Z0 + 12 + i) * L + n] = (ed - W[(EDXP + i) * L + n]) * (1.0 / dt) * sc[12 + i]
            W[(EDXP + i) * L + n] = ed
        W[(Z0 + 6) * L + n] = W[X * L + n] * sc[6]
        W[(Z0 + 7) * L + n] = W[Y * L + n] * sc[7]
        W[(Z0 + 8) * L + n] = W[PSI * L + n] * sc[8]
    for r in range(M):  # logits: lanes innermost, the table shared
        for n in range(L):
            W[(G0 + r) * L + n] = Cf[r, NZ]
        for j in range(NZ):
            cj = Cf[r, j]
            for n in range(L):
                W[(G0 + r) * L + n] += W[(Z0 + j) * L + n] * cj
    for n in range(L):
        W[GMAX * L + n] = W[G0 * L + n]
    for r in range(1, M):
        for n in range(L):
            g = W[(G0 + r) * L + n]
            gm = W[GMAX * L + n]
            W[GMAX * L + n] = g if g > gm else gm
    for n in range(L):
        W[TOT * L + n] = 0.0
    for r in range(M):
        for n in range(L):
            w = exp_nonpositive(W[(G0 + r) * L + n] - W[GMAX * L + n])
            W[(XI0 + r) * L + n] = w
            W[TOT * L + n] += w
    for n in range(L):
        W[TOT * L + n] = 1.0 / W[TOT * L + n]
        W[FX * L + n] = 0.0
        W[FY * L + n] = 0.0
        W[FP * L + n] = 0.0
        sx = W[SX * L + n]
        sy = W[SY * L + n]
        sp = W[SP * L + n]
        W[NRM * L + n] = 1.0 / (1.0 + dt * g_w * b_w * math.sqrt(sx * sx + sy * sy + sp * sp))
    for r in range(M):
        for n in range(L):
            xi = W[(XI0 + r) * L + n] * W[TOT * L + n]
            W[(XI0 + r) * L + n] = xi
            W[FX * L + n] += W[(TH0 + 3 * r) * L + n] * xi
            W[FY * L + n] += W[(TH0 + 3 * r + 1) * L + n] * xi
            W[FP * L + n] += W[(TH0 + 3 * r + 2) * L + n] * xi
            gx = dt * g_w * xi
            sh = W[NRM * L + n]
            W[(TH0 + 3 * r) * L + n] = (W[(TH0 + 3 * r) * L + n] + gx * W[SX * L + n]) * sh
            W[(TH0 + 3 * r + 1) * L + n] = (W[(TH0 + 3 * r + 1) * L + n] + gx * W[SY * L + n]) * sh
            W[(TH0 + 3 * r + 2) * L + n] = (W[(TH0 + 3 * r + 2) * L + n] + gx * W[SP * L + n]) * sh
    for n in range(L):  # tau = M_hat J^T (a - f_hat - J_dot nu)
        c = W[C * L + n]
        s = W[S * L + n]
        r_ = W[R * L + n]
        ax = W[AX * L + n] - W[FX * L + n] + r_ * (s * W[U * L + n] + c * W[V * L + n])
        ay = W[AY * L + n] - W[FY * L + n] - r_ * (c * W[U * L + n] - s * W[V * L + n])
        ap = W[AP * L + n] - W[FP * L + n]
        bu = c * ax + s * ay
        bv = -s * ax + c * ay
        W[TU * L + n] = p[22] * bu + p[23] * bv + p[24] * ap
        W[TV * L + n] = p[25] * bu + p[26] * bv + p[27] * ap
        W[TR * L + n] = p[28] * bu + p[29] * bv + p[30] * ap
    # ---- RK4
    h = dt
    derivative(W, U, V, R, C, S, f, p)
    accumulate(W, h / 6.0, True)
    stage_state(W, 0.5 * h)
    derivative(W, UU, VV, RR, CC, SS, f, p)
    accumulate(W, h / 3.0, False)
    stage_state(W, 0.5 * h)
    derivative(W, UU, VV, RR, CC, SS, f, p)
    accumulate(W, h / 3.0, False)
    stage_state(W, h)
    derivative(W, UU, VV, RR, CC, SS, f, p)
    accumulate(W, h / 6.0, False)
    for n in range(L):
        W[X * L + n] += W[ACCX * L + n]
        W[Y * L + n] += W[ACCY * L + n]
        dpsi = W[ACCP * L + n]
        W[PSI * L + n] += dpsi
        W[U * L + n] += W[ACCU * L + n]
        W[V * L + n] += W[ACCV * L + n]
        W[R * L + n] += W[ACCR * L + n]
        d2 = dpsi * dpsi
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
        sd = dpsi * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 / 5040.0)))
        c = W[C * L + n]
        s = W[S * L + n]
        c2 = c * cd - s * sd
        s2 = s * cd + c * sd
        nrm = 1.5 - 0.5 * (c2 * c2 + s2 * s2)
        W[C * L + n] = c2 * nrm
        W[S * L + n] = s2 * nrm


@njit(fastmath=_FASTMATH, error_model="numpy")
def run(W, Cf, sc, p, eta_d, f, dt, n_steps, inv_q, lam, kap, qp, g_w, b_w):
    for _ in range(n_steps):
        step(W, Cf, sc, p, eta_d, f, dt, inv_q, lam, kap, qp, g_w, b_w)


def _worker(lane: int | None, out: Path) -> None:
    """Time the probe at this process's L and save the final state (one lane, or all)."""
    rng = np.random.default_rng(0)
    x0 = rng.uniform(-2000.0, 0.0, 16)
    y0 = rng.uniform(-2000.0, 0.0, 16)
    W = np.zeros(NW * LANES)
    W[X * LANES : (X + 1) * LANES] = x0[lane] if lane is not None else np.resize(x0, LANES)
    W[Y * LANES : (Y + 1) * LANES] = y0[lane] if lane is not None else np.resize(y0, LANES)
    W[C * LANES : (C + 1) * LANES] = 1.0
    Cf = rng.uniform(-1.0, 1.0, (M, NZ + 1))
    scale = [2000, 2000, 3.14, 100, 100, 1, 2000, 2000, 3.14, 100, 100, 1, 10, 10, 1.0]
    sc = 1.0 / np.array(scale)
    p = np.zeros(31)
    p[0:3] = (1e5, 3e4, 8e4)
    p[5:7] = (0.5, 0.1)
    p[9] = p[13] = 1e-5
    p[17] = 1e-9
    p[18:22] = (1.0, 2.0, 3.0, 4.0)
    p[22] = p[26] = 1e5
    p[30] = 1e9
    fixed = (Cf, sc, p, np.zeros(3), np.zeros(3), 0.01)
    gains = (1.0 / 3.0, np.array([2.0, 4.0, 2.0]), np.array([5.0, 5.0, 5.0]), 0.6, 2.0, 0.01)
    run(W.copy(), *fixed, 10, *gains)  # compile
    n_steps = 3000
    best = math.inf
    for _ in range(5):
        w = W.copy()
        t0 = time.thread_time()
        run(w, *fixed, n_steps, *gains)
        best = min(best, time.thread_time() - t0)
    state = w.reshape(NW, LANES)
    np.save(out, state[:, 0] if lane is not None else state)
    print(f"{best / n_steps / LANES * 1e9:.1f}")


def _spawn(lanes: int, contract: bool, runtime: bool, lane: int | None, out: Path) -> float:
    env = {
        **os.environ,
        "PROBE_LANES": str(lanes),
        "PROBE_CONTRACT": "1" if contract else "0",
        "PROBE_RUNTIME_LANES": "1" if runtime else "0",
    }
    cmd = [sys.executable, __file__, "--worker", str(out)] + (
        [str(lane)] if lane is not None else []
    )
    done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return float(done.stdout.strip().splitlines()[-1])


def _engine_ns_per_step() -> float:
    """The engine's cost per run-step on one core: a serial 64-run yang2019 batch, 30 s."""
    from stratoship import MetricsOnly, scenario_preset
    from stratoship.simulate import draw, simulate_draws

    sc = scenario_preset("yang2019").with_changes(duration=30.0)
    law = sc.law("fls-ftsmc")
    d = draw(sc, seed=0, start=0, stop=64)
    simulate_draws(sc, law, d, save=MetricsOnly(), parallel=False)
    best = math.inf
    for _ in range(3):
        t0 = time.thread_time()
        simulate_draws(sc, law, d, save=MetricsOnly(), parallel=False)
        best = min(best, time.thread_time() - t0)
    return best / (64 * sc.n_steps) * 1e9


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--worker":
        _worker(int(sys.argv[3]) if len(sys.argv) > 3 else None, Path(sys.argv[2]))
        return
    print(f"engine, serial 64-run batch      : {_engine_ns_per_step():6.1f} ns per run-step")
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        configs = (
            (True, False, "contraction, L compiled in"),
            (False, False, "no contraction, L compiled in"),
            (True, True, "contraction, L at run time"),
        )
        for contract, runtime, label in configs:
            tag = f"c{contract:d}r{runtime:d}"
            costs = {
                n: _spawn(n, contract, runtime, None, tmp / f"{tag}-L{n}.npy") for n in (1, 16, 64)
            }
            batch = np.load(tmp / f"{tag}-L16.npy")
            same = 0
            for k in range(8):
                _spawn(1, contract, runtime, k, tmp / f"{tag}-k{k}.npy")
                same += np.array_equal(
                    batch[:, k], np.load(tmp / f"{tag}-k{k}.npy"), equal_nan=True
                )
            print(
                f"lanes, {label:30s}: L = 1 / 16 / 64: "
                + " / ".join(f"{costs[n]:.1f}" for n in (1, 16, 64))
                + f" ns per run-step; {same} of 8 lanes bit-identical to the run alone"
            )


if __name__ == "__main__":
    main()
