"""Compiled allocation: the algorithm of :mod:`stratoship.actuators.allocation` in numba.

:func:`allocate_lane` is one call for one airship: scalar loops over the arrays of an
:class:`~stratoship.actuators.allocation.AllocationPack` and an
:class:`~stratoship.actuators.allocation.AllocationWorkspace` built once (nothing is
allocated inside), writing the commands into the caller's arrays. The tests hold it equal
to the NumPy reference :func:`stratoship.actuators.allocation.allocate`.

The active set (:func:`_active_set`) is the reference's primal method in its range-space
form: ``H`` factored once (kept for a layout whose ``A`` never changes), each constraint
transformed once as it enters, an iteration a system of the working set's size; the
optimum on the final working set from one elimination of the full KKT system; and each
lane started from its own last optimum and working set (``warm``), where that point is
still feasible. One 24 h ``station-calm`` run of NTSMC, saturated all day, took 11-12 s
with the full KKT system eliminated at every iteration from ``phi = 0``
(docs/station-keeping.md, "Speed").

Every function here is compiled without numba's reference counting (``_nrt=False``): they
allocate nothing, and a call would otherwise increment and decrement, atomically, every
array of the pack and the workspace it is passed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Literal, TypeVar, cast

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship.actuators.allocation import AllocationPack, AllocationWorkspace

__all__ = ["allocate_lane", "borrowed"]

F = TypeVar("F", bound=Callable[..., Any])

#: numba's ``_nrt=False``: no reference counting (a keyword numba's type stubs do not list).
_NO_NRT: dict[str, Any] = {"_nrt": False}


def borrowed(error_model: Literal["python", "numpy"] = "python") -> Callable[[F], F]:
    """``njit(cache=True, error_model=...)`` without reference counting, for compiled
    functions that allocate nothing (the module doc)."""
    return cast("Callable[[F], F]", njit(cache=True, error_model=error_model, **_NO_NRT))


FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# the constants of allocation.py, repeated as literals so the compiled code folds them
_FIXED = 0
_VECTORED = 1
_FIN = 2
_ALWAYS = 0
_FORWARD = 1
_REVERSE = 2
_EXACT = 0
_SATURATED = 1
_MAX_ITER = 2
_FEAS_TOL = 1e-11
_STEP_TOL = 1e-9
_PIVOT_TOL = 1e-11
#: a pivot of a range-space system (the working set's, the polish's) at most this times
#: its largest entry means dependent rows
_DEPENDENT_TOL = 1e-13
#: how far outside a limit the last optimum may lie and still start the active set (the
#: optimum from the KKT system lies up to about 1e-9 off its own constraints)
_WARM_TOL = 1e-8


@njit(cache=True, inline="always")
def _largest(K: FloatArray, m: int) -> float:  # pragma: no cover
    """The largest ``|K[i, j]|`` of the ``m x m`` block."""
    scale = 0.0
    for i in range(m):
        for j in range(m):
            a = abs(K[i, j])
            if a > scale:
                scale = a
    return scale


@njit(cache=True, inline="always")
def _awa(A: FloatArray, w: FloatArray, K: FloatArray) -> None:  # pragma: no cover
    """``A W^-1 A^T`` (3 x 3) into ``K[:3, :3]``."""
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for j in range(A.shape[1]):
                acc += A[r, j] * A[c, j] / w[j]
            K[r, c] = acc


@njit(cache=True, inline="always")
def _pivot(K: FloatArray, col: int, m: int) -> tuple[int, float]:  # pragma: no cover
    """Column ``col``'s partial pivot: the first row at or below ``col`` of the largest
    ``|K[i, col]|``, and that value."""
    piv = col
    best = abs(K[col, col])
    for i in range(col + 1, m):
        a = abs(K[i, col])
        if a > best:
            best = a
            piv = i
    return piv, best


@borrowed()
def _gauss(K: FloatArray, m: int, x: FloatArray, rel_tol: float) -> bool:  # pragma: no cover
    """Solve the ``m x m`` system augmented in ``K[:m, :m + 1]`` into ``x[:m]`` (in place).

    Gaussian elimination with partial pivoting. Returns False when a pivot is at most
    ``rel_tol`` times the largest entry (exactly zero for ``rel_tol = 0``).
    """
    scale = _largest(K, m)
    if scale == 0.0:
        return m == 0
    for col in range(m):
        piv, best = _pivot(K, col, m)
        if best <= rel_tol * scale or best == 0.0:
            return False
        if piv != col:
            for j in range(col, m + 1):
                t = K[col, j]
                K[col, j] = K[piv, j]
                K[piv, j] = t
        inv = 1.0 / K[col, col]
        for i in range(col + 1, m):
            factor = K[i, col] * inv
            if factor != 0.0:
                for j in range(col, m + 1):
                    K[i, j] -= factor * K[col, j]
    for i in range(m - 1, -1, -1):
        acc = K[i, m]
        for j in range(i + 1, m):
            acc -= K[i, j] * x[j]
        x[i] = acc / K[i, i]
    return True


@borrowed()
def _eliminate3(
    K: FloatArray, LU: FloatArray, piv: IntArray, rel_tol: float
) -> bool:  # pragma: no cover
    """The elimination of :func:`_gauss` on the ``3 x 3`` matrix ``K[:3, :3]``, kept.

    Into ``LU`` the upper triangle and, below it, each column's multipliers (at the rows
    they had when that column was eliminated), into ``piv`` each column's pivot row; with
    :func:`_replay3` on a right-hand side it is :func:`_gauss` on ``K[:3, :4]``, operation
    for operation (so to the bit). Returns False where :func:`_gauss` would.
    """
    for i in range(3):
        for j in range(3):
            LU[i, j] = K[i, j]
    scale = _largest(LU, 3)
    if scale == 0.0:
        return False
    for col in range(3):
        p, best = _pivot(LU, col, 3)
        if best <= rel_tol * scale or best == 0.0:
            return False
        piv[col] = p
        if p != col:
            for j in range(col, 3):
                t = LU[col, j]
                LU[col, j] = LU[p, j]
                LU[p, j] = t
        inv = 1.0 / LU[col, col]
        for i in range(col + 1, 3):
            factor = LU[i, col] * inv
            if factor != 0.0:
                for j in range(col + 1, 3):
                    LU[i, j] -= factor * LU[col, j]
            LU[i, col] = factor
    return True


@borrowed()
def _replay3(LU: FloatArray, piv: IntArray, r0: float, r1: float, r2: float,
             x: FloatArray) -> None:  # pragma: no cover  # fmt: skip
    """:func:`_gauss`'s work on the right-hand side ``[r0, r1, r2]``, from
    :func:`_eliminate3`'s record: the solution into ``x[:3]`` (worked in place)."""
    x[0] = r0
    x[1] = r1
    x[2] = r2
    for col in range(3):
        p = piv[col]
        if p != col:
            t = x[col]
            x[col] = x[p]
            x[p] = t
        for i in range(col + 1, 3):
            factor = LU[i, col]
            if factor != 0.0:
                x[i] -= factor * x[col]
    for i in range(2, -1, -1):
        acc = x[i]
        for j in range(i + 1, 3):
            acc -= LU[i, j] * x[j]
        x[i] = acc / LU[i, i]


@borrowed()
def _con_dot(pack: AllocationPack, k: int, v: FloatArray) -> float:  # pragma: no cover
    out: float = pack.con_g1[k] * v[pack.con_j1[k]] + pack.con_g2[k] * v[pack.con_j2[k]]
    return out


@borrowed()
def _feasible(
    pack: AllocationPack, ws: AllocationWorkspace, v: FloatArray
) -> bool:  # pragma: no cover
    for k in range(pack.con_h.shape[0]):
        if ws.enabled[k] and _con_dot(pack, k, v) > pack.con_h[k] + _FEAS_TOL:
            return False
    return True


@borrowed()
def _polish_futile(
    pack: AllocationPack, A: FloatArray, w: FloatArray, phi: FloatArray, b0: float, b1: float,
    b2: float, gamma: float,
) -> bool:  # pragma: no cover  # fmt: skip
    """True where the polish cannot meet the demand: its result would be discarded.

    ``phi`` is the WLS optimum, ``J = gamma |A phi - b|^2 + phi^T W phi`` at its least. A
    polish that succeeds gives an ``x`` within every limit (so ``|x_j| <= reach_j``, the
    variable's largest normalised reach: 1, or ``|T_min| / T_max`` for a propeller that
    reverses further) with each row of ``A x - b`` within ``1e-9 max(1, |b|)``, so
    ``J(x) <= E_max + 3 gamma (1e-9 max(1, |b|))^2`` with ``E_max = sum_j w_j reach_j^2``,
    and the optimum is below that. A residual with ``gamma |A phi - b|^2`` above twice that
    (plus 1) therefore proves the polish would fail, and skipping it changes nothing.
    """
    r2 = 0.0
    for r in range(3):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[r, j] * phi[j]
        br = b0 if r == 0 else (b1 if r == 1 else b2)
        r2 += (acc - br) * (acc - br)
    e_max = 0.0
    for j in range(A.shape[1]):
        i = pack.var_owner[j]
        reach = 1.0
        if pack.act_kind[i] != _FIN and pack.T_max[i] > 0.0:
            back = -pack.T_min[i] / pack.T_max[i]
            reach = back if back > reach else reach
        e_max += w[j] * reach * reach
    bmax = max(1.0, abs(b0), abs(b1), abs(b2))
    return gamma * r2 > 2.0 * (e_max + 3.0 * gamma * (1e-9 * bmax) ** 2) + 1.0


@borrowed()
def _factor_h(pack: AllocationPack, ws: AllocationWorkspace, A: FloatArray,
              w: FloatArray) -> None:  # pragma: no cover  # fmt: skip
    """``H = gamma A^T A + W`` into ``ws.H`` and its Cholesky factor into ``ws.L_H``.

    ``H`` is positive definite: every weight is > 0 (the layout's validation).
    """
    n = A.shape[1]
    gamma = pack.gamma
    H = ws.H
    L = ws.L_H
    for i in range(n):
        for j in range(n):
            H[i, j] = gamma * (A[0, i] * A[0, j] + A[1, i] * A[1, j] + A[2, i] * A[2, j])
        H[i, i] += w[i]
    for j in range(n):
        d = H[j, j]
        for q in range(j):
            d -= L[j, q] * L[j, q]
        d = math.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            acc = H[i, j]
            for q in range(j):
                acc -= L[i, q] * L[j, q]
            L[i, j] = acc / d


@borrowed()
def _transform(pack: AllocationPack, ws: AllocationWorkspace, k: int,
               n: int) -> None:  # pragma: no cover  # fmt: skip
    """Constraint ``k``'s ``UG[k] = L_H^-1 g_k`` and ``VG[k] = L_H^-T UG[k] = H^-1 g_k``."""
    L = ws.L_H
    u = ws.UG
    v = ws.VG
    j1 = pack.con_j1[k]
    j2 = pack.con_j2[k]
    for i in range(n):
        acc = 0.0
        if i == j1:
            acc += pack.con_g1[k]
        if i == j2:
            acc += pack.con_g2[k]
        for q in range(i):
            acc -= L[i, q] * u[k, q]
        u[k, i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = u[k, i]
        for q in range(i + 1, n):
            acc -= L[q, i] * v[k, q]
        v[k, i] = acc / L[i, i]


@borrowed()
def _active_set(
    pack: AllocationPack, ws: AllocationWorkspace, A: FloatArray, w: FloatArray, b0: float,
    b1: float, b2: float, keep: bool, warm: FloatArray, lane: int,
) -> int:  # pragma: no cover  # fmt: skip
    """The WLS problem ``min gamma |A phi - b|^2 + phi^T W phi`` s.t. ``G phi <= h`` (the
    enabled rows) by a primal active set, into ``ws.phi``; returns the working set's size
    ``m``, or ``-m - 1`` where the iteration limit was reached.

    The start: the lane's last optimum and working set, kept in ``warm[:, lane]``
    (:func:`allocate_lane`), where every constraint of that set is enabled and the point
    is within every enabled limit to :data:`_WARM_TOL`; else ``phi = 0`` (feasible: every
    set holds 0). The optimum is unique (``H`` is positive definite), so the start changes
    the iterations, not the answer (to rounding).

    Range-space (Nocedal & Wright 2006, section 16.5; Goldfarb & Idnani 1983): with
    ``H = gamma A^T A + W = L L^T`` factored once (kept with ``keep``: ``A`` never
    changes), the unconstrained optimum ``y0 = -H^-1 c`` (``c = -gamma A^T b``), and for
    each constraint that enters the working set ``u_k = L^-1 g_k`` and ``v_k = H^-1 g_k``,
    the iterate of working set ``W`` is ``x = y0 - V_W^T lambda`` with the multipliers from
    ``(G_W H^-1 G_W^T) lambda = G_W y0 - h_W``, a system of the working set's size (its
    matrix, the Gram matrix of the ``u``, updated as constraints enter and leave). The
    iterates, multipliers and working sets are those of the full KKT system
    ``[H G_W^T; G_W 0] [x; lambda] = [-c; h_W]`` (the NumPy reference's), to rounding.
    """
    n = A.shape[1]
    n_con = pack.con_h.shape[0]
    phi, p, y0, have, work = ws.phi, ws.p, ws.y0, ws.have, ws.work_list
    if not (keep and ws.ready[3] == 1):
        _factor_h(pack, ws, A, w)
        for k in range(n_con):
            have[k] = 0
        ws.ready[3] = 1 if keep else 0
    L = ws.L_H
    gamma = pack.gamma
    for i in range(n):  # y0 = H^-1 (gamma A^T b): L z = t, then L^T y0 = z
        acc = gamma * (A[0, i] * b0 + A[1, i] * b1 + A[2, i] * b2)
        for q in range(i):
            acc -= L[i, q] * y0[q]
        y0[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = y0[i]
        for q in range(i + 1, n):
            acc -= L[q, i] * y0[q]
        y0[i] = acc / L[i, i]
    for k in range(n_con):
        ws.in_set[k] = 0
    for i in range(n):
        phi[i] = 0.0
    m = 0
    if warm.shape[0] > 0 and warm[0, lane] >= 0.0:
        m_warm = int(warm[0, lane])
        ok = True
        for q in range(m_warm):
            if ws.enabled[int(warm[1 + n + q, lane])] == 0:
                ok = False
        if ok:
            for j in range(n):
                p[j] = warm[1 + j, lane]
            for k in range(n_con):
                if ws.enabled[k] and _con_dot(pack, k, p) > pack.con_h[k] + _WARM_TOL:
                    ok = False
                    break
        if ok:
            for j in range(n):
                phi[j] = p[j]
            for q in range(m_warm):
                m = _enter(pack, ws, int(warm[1 + n + q, lane]), m, n)
    m = _iterate(pack, ws, n, n_con, m)
    if m >= 0:
        _final_iterate(pack, ws, A, b0, b1, b2, m)
    if warm.shape[0] > 0:
        warm[0, lane] = float(m) if m >= 0 else -1.0
        for j in range(n):
            warm[1 + j, lane] = phi[j]
        for q in range(m):
            warm[1 + n + q, lane] = float(work[q])
    return m


@borrowed()
def _enter(pack: AllocationPack, ws: AllocationWorkspace, k: int, m: int,
           n: int) -> int:  # pragma: no cover  # fmt: skip
    """Constraint ``k`` into the working set at position ``m``; returns ``m + 1``."""
    UG, S, work = ws.UG, ws.S, ws.work_list
    if ws.have[k] == 0:
        _transform(pack, ws, k, n)
        ws.have[k] = 1
    for q in range(m + 1):
        acc = 0.0
        kq = k if q == m else work[q]
        for j in range(n):
            acc += UG[k, j] * UG[kq, j]
        S[m, q] = acc
        S[q, m] = acc
    work[m] = k
    ws.in_set[k] = 1
    return m + 1


@borrowed()
def _iterate(pack: AllocationPack, ws: AllocationWorkspace, n: int, n_con: int,
             m: int) -> int:  # pragma: no cover  # fmt: skip
    """:func:`_active_set`'s iterations from ``ws.phi`` and a working set of ``m``."""
    phi, p, x, K, S, y0 = ws.phi, ws.p, ws.x, ws.K, ws.S, ws.y0
    VG, work = ws.VG, ws.work_list
    for _ in range(4 * (n_con + n) + 20):
        for q in range(m):
            for r in range(m):
                K[q, r] = S[q, r]
            k = work[q]
            K[q, m] = _con_dot(pack, k, y0) - pack.con_h[k]
        if m > 0 and not _gauss(K, m, x, _DEPENDENT_TOL):  # dependent: drop the newest
            m -= 1
            ws.in_set[work[m]] = 0
            continue
        pmax = 0.0
        for j in range(n):
            acc = y0[j]
            for q in range(m):
                acc -= x[q] * VG[work[q], j]
            p[j] = acc - phi[j]
            if abs(p[j]) > pmax:
                pmax = abs(p[j])
        if pmax <= _STEP_TOL:
            if m == 0:
                return 0
            qmin = 0
            big = 0.0
            for q in range(m):
                if abs(x[q]) > big:
                    big = abs(x[q])
                if x[q] < x[qmin]:
                    qmin = q
            if x[qmin] >= -_STEP_TOL * (1.0 + big):
                return m
            ws.in_set[work[qmin]] = 0
            for q in range(qmin, m - 1):
                work[q] = work[q + 1]
                for r in range(m):
                    S[q, r] = S[q + 1, r]
            for q in range(m - 1):
                for r in range(qmin, m - 1):
                    S[q, r] = S[q, r + 1]
            m -= 1
            continue
        # the blocking constraint: the least room (h_k - g_k phi) / (g_k p) of those that
        # p moves towards, compared as room < step * (g_k p) (no division per constraint)
        step = 1.0
        block = -1
        g1, g2, j1, j2, h = pack.con_g1, pack.con_g2, pack.con_j1, pack.con_j2, pack.con_h
        for k in range(n_con):
            gp = g1[k] * p[j1[k]] + g2[k] * p[j2[k]]
            if gp > 1e-14 and ws.enabled[k] == 1 and ws.in_set[k] == 0:
                num = h[k] - (g1[k] * phi[j1[k]] + g2[k] * phi[j2[k]])
                if num < step * gp:
                    room = num / gp
                    step = room if room > 0.0 else 0.0
                    block = k
        for j in range(n):
            phi[j] += step * p[j]
        if block >= 0 and m < work.shape[0]:  # (a full working set has no step to block)
            m = _enter(pack, ws, block, m, n)
    return -m - 1


@borrowed()
def _final_iterate(pack: AllocationPack, ws: AllocationWorkspace, A: FloatArray, b0: float,
                   b1: float, b2: float, m: int) -> None:  # pragma: no cover  # fmt: skip
    """The optimum on the final working set from the full KKT system
    ``[H G_W^T; G_W 0] [phi; lambda] = [-c; h_W]``, into ``ws.phi`` (unless singular).

    The range-space iterate ``y0 - V_W^T lambda`` is a sum of terms of the multipliers'
    size, about ``gamma`` times the residual, that cancel: deep in saturation (a demand a
    thousand times the propellers') it is off by an ulp of 1e9, ~1e-7 of a propeller's
    capacity. One elimination of the KKT system at the end gives the optimum to the
    NumPy reference's accuracy (its rounding is about 1e-10).
    """
    n = A.shape[1]
    K, H, x, work = ws.K, ws.H, ws.x, ws.work_list
    gamma = pack.gamma
    size = n + m
    for i in range(size):
        for j in range(size + 1):
            K[i, j] = 0.0
    for i in range(n):
        for j in range(n):
            K[i, j] = H[i, j]
        K[i, size] = gamma * (A[0, i] * b0 + A[1, i] * b1 + A[2, i] * b2)
    for q in range(m):
        k = work[q]
        j1 = pack.con_j1[k]
        j2 = pack.con_j2[k]
        K[n + q, j1] += pack.con_g1[k]
        K[n + q, j2] += pack.con_g2[k]
        K[j1, n + q] += pack.con_g1[k]
        K[j2, n + q] += pack.con_g2[k]
        K[n + q, size] = pack.con_h[k]
    if _gauss(K, size, x, 0.0):
        for j in range(n):
            ws.phi[j] = x[j]


@borrowed()
def _polish(
    pack: AllocationPack, ws: AllocationWorkspace, A: FloatArray, w: FloatArray, b0: float,
    b1: float, b2: float, m: int,
) -> bool:  # pragma: no cover  # fmt: skip
    """``min phi^T W phi`` s.t. ``A phi = b`` and ``G_W phi = h_W`` (the working set's
    rows): True, with the result in ``ws.phi``, where it exists, is within every enabled
    limit and meets ``b`` to ``1e-9 max(1, |b|)``.

    Range-space: with ``C = [A; G_W]``, ``phi = W^-1 C^T xi`` and
    ``(C W^-1 C^T) xi = [b; h_W]``, a system of size ``3 + m`` (``W`` is diagonal).
    """
    n = A.shape[1]
    K, x, cand, work = ws.K, ws.x, ws.p, ws.work_list
    size = 3 + m
    _awa(A, w, K)
    for q in range(m):
        k = work[q]
        j1 = pack.con_j1[k]
        j2 = pack.con_j2[k]
        g1 = pack.con_g1[k]
        g2 = pack.con_g2[k]
        for r in range(3):
            v = g1 * A[r, j1] / w[j1] + g2 * A[r, j2] / w[j2]
            K[3 + q, r] = v
            K[r, 3 + q] = v
        for t in range(m):
            kt = work[t]
            i1 = pack.con_j1[kt]
            i2 = pack.con_j2[kt]
            e1 = pack.con_g1[kt]
            e2 = pack.con_g2[kt]
            acc = 0.0
            if j1 == i1:
                acc += g1 * e1 / w[j1]
            if j1 == i2:
                acc += g1 * e2 / w[j1]
            if j2 == i1:
                acc += g2 * e1 / w[j2]
            if j2 == i2:
                acc += g2 * e2 / w[j2]
            K[3 + q, 3 + t] = acc
        K[3 + q, size] = pack.con_h[k]
    K[0, size] = b0
    K[1, size] = b1
    K[2, size] = b2
    if not _gauss(K, size, x, _DEPENDENT_TOL):
        return False
    for j in range(n):
        cand[j] = A[0, j] * x[0] + A[1, j] * x[1] + A[2, j] * x[2]
    for q in range(m):
        k = work[q]
        cand[pack.con_j1[k]] += pack.con_g1[k] * x[3 + q]
        cand[pack.con_j2[k]] += pack.con_g2[k] * x[3 + q]
    for j in range(n):
        cand[j] /= w[j]
    if not _feasible(pack, ws, cand):
        return False
    bmax = max(1.0, abs(b0), abs(b1), abs(b2))
    for r in range(3):
        acc = 0.0
        for j in range(n):
            acc += A[r, j] * cand[j]
        br = b0 if r == 0 else (b1 if r == 1 else b2)
        if abs(acc - br) > 1e-9 * bmax:
            return False
    for j in range(n):
        ws.phi[j] = cand[j]
    return True


@borrowed()
def allocate_lane(
    pack: AllocationPack,
    ws: AllocationWorkspace,
    Q: float,
    tau_x: float,
    tau_y: float,
    tau_n: float,
    alpha_prev: FloatArray,
    out_f: FloatArray,
    out_thrust: FloatArray,
    out_angle: FloatArray,
    out_delta: FloatArray,
    out_tau: FloatArray,
    fixed: bool,
    warm: FloatArray,
    lane: int,
) -> int:  # pragma: no cover  (compiled; tests/test_allocation.py checks it)
    """Allocate ``tau`` for one airship (compiled twin of ``allocation.allocate``).

    Parameters
    ----------
    pack : AllocationPack
        The layout's arrays (:func:`~stratoship.actuators.allocation.allocation_pack`).
    ws : AllocationWorkspace
        This lane's scratch arrays
        (:func:`~stratoship.actuators.allocation.allocation_workspace`).
    Q : float
        Dynamic pressure at the fins, Pa (>= 0).
    tau_x, tau_y, tau_n : float
        Demanded X (N), Y (N), N (N m), body axes.
    alpha_prev : numpy.ndarray, shape (n_propellers,)
        Present propeller angles, rad (kept by a vectored propeller asked for no thrust).
    out_f : numpy.ndarray, shape (n,)
        Written: the allocated forces, N.
    out_thrust, out_angle : numpy.ndarray, shape (n_propellers,)
        Written: thrust (N) and angle (rad) commands.
    out_delta : numpy.ndarray, shape (n_fins,)
        Written: fin deflections, rad.
    out_tau : numpy.ndarray, shape (3,)
        Written: the delivered ``B f`` (N, N, N m); the residual is ``tau - out_tau``.
    fixed : bool
        ``pack`` is the one ``ws`` was last called with, and its ``B`` and capacities do not
        change between calls (a layout without fins: a fin's capacity depends on ``Q``).
        The normalised effectiveness, the pseudo-inverse's elimination and the active set's
        factored ``H`` are then kept in ``ws`` from the first call (the same numbers, not
        computed again).
    warm : numpy.ndarray, shape (1 + 2 n, L) or (0, L)
        Each lane's last saturated allocation: ``warm[0, lane]`` its working set's size
        (-1: none), ``warm[1:1 + n, lane]`` its optimum, ``warm[1 + n:, lane]`` the working
        set's constraints; the active set starts there (:func:`_active_set`) and writes it
        anew. Zero rows: always from ``phi = 0``.
    lane : int
        The column of ``warm``.

    Returns
    -------
    int
        0 exact, 1 saturated, 2 the active-set iteration limit was reached.
    """
    B = pack.B
    n = B.shape[1]
    n_act = pack.act_kind.shape[0]
    n_con = pack.con_h.shape[0]
    A, s, phi, w, K, x = ws.A, ws.s, ws.phi, ws.w, ws.K, ws.x
    b0 = tau_x / pack.tau_scale[0]
    b1 = tau_y / pack.tau_scale[1]
    b2 = tau_n / pack.tau_scale[2]
    ready = ws.ready
    if not (fixed and ready[0] == 1):
        for j in range(n):
            s[j] = pack.cap_const[j] + pack.cap_per_Q[j] * Q
            w[j] = pack.weight[j]
            for r in range(3):
                A[r, j] = B[r, j] * s[j] / pack.tau_scale[r]
        # 1. weighted pseudo-inverse: lambda = (A W^-1 A^T)^-1 b, phi0 = W^-1 A^T lambda
        _awa(A, w, K)
        ready[1] = 1 if _eliminate3(K, ws.LU, ws.piv, _PIVOT_TOL) else 0
        ready[0] = 1 if fixed else 0
        ready[3] = 0  # a new A: H to be factored again
    have_phi0 = ready[1] == 1
    if have_phi0:
        _replay3(ws.LU, ws.piv, b0, b1, b2, x)
        l0, l1, l2 = x[0], x[1], x[2]
        for j in range(n):
            phi[j] = (A[0, j] * l0 + A[1, j] * l1 + A[2, j] * l2) / w[j]
    for i in range(n_act):
        ws.lobe[i] = _FORWARD
        if have_phi0 and pack.act_kind[i] == _VECTORED and pack.act_rev[i] == 1:
            j = pack.act_var[i]
            c = pack.act_centre[i]
            if phi[j] * math.cos(c) + phi[j + 1] * math.sin(c) < 0.0:
                ws.lobe[i] = _REVERSE
    if ready[2] == 0:  # the first call: does any constraint depend on a lobe?
        ready[2] = 1
        for k in range(n_con):
            if pack.con_lobe[k] != _ALWAYS:
                ready[2] = 2
        for k in range(n_con):
            ws.enabled[k] = 1
    if ready[2] == 2:  # else every constraint is enabled, as the first call set
        for k in range(n_con):
            lk = pack.con_lobe[k]
            ws.enabled[k] = 1 if (lk == _ALWAYS or lk == ws.lobe[pack.con_owner[k]]) else 0

    status = _SATURATED
    if have_phi0 and _feasible(pack, ws, phi):
        status = _EXACT
    else:
        # 2. WLS by a primal active set from phi = 0, range-space (H factored once)
        m = _active_set(pack, ws, A, w, b0, b1, b2, fixed, warm, lane)
        status = _MAX_ITER if m < 0 else _SATURATED
        m = -m - 1 if m < 0 else m
        # 3. polish: min phi^T W phi s.t. A phi = b, G_W phi = h_W; not tried where the
        # optimum's residual proves it would fail (the same result; 3 % of a saturated call)
        futile = status == _SATURATED and _polish_futile(pack, A, w, phi, b0, b1, b2,
                                                         pack.gamma)  # fmt: skip
        if not futile and _polish(pack, ws, A, w, b0, b1, b2, m):
            status = _EXACT

    # 4. commands, and the forces they make
    n_prop = 0
    for i in range(n_act):
        if pack.act_kind[i] != _FIN:
            n_prop += 1
    for i in range(n_act):
        j = pack.act_var[i]
        kind = pack.act_kind[i]
        if kind == _FIXED:
            T = min(max(phi[j] * s[j], pack.T_min[i]), pack.T_max[i])
            out_thrust[i] = T
            out_angle[i] = pack.act_centre[i]
            out_f[j] = T
        elif kind == _VECTORED:
            fx = phi[j] * s[j]
            fy = phi[j + 1] * s[j + 1]
            mag = math.hypot(fx, fy)
            if mag <= 1e-12 * pack.T_max[i]:
                T = 0.0
                a = min(max(alpha_prev[i], pack.act_min[i]), pack.act_max[i])
            else:
                if ws.lobe[i] == _REVERSE:
                    T = -mag
                    a = math.atan2(-fy, -fx)
                else:
                    T = mag
                    a = math.atan2(fy, fx)
                if pack.act_full[i] == 0:
                    c = pack.act_centre[i]
                    h = pack.act_half[i]
                    d = a - c
                    d = d - 2.0 * math.pi * np.round(d / (2.0 * math.pi))
                    a = c + min(max(d, -h), h)
                    a = min(max(a, pack.act_min[i]), pack.act_max[i])
                T = min(max(T, pack.T_min[i]), pack.T_max[i])
            out_thrust[i] = T
            out_angle[i] = a
            out_f[j] = T * math.cos(a)
            out_f[j + 1] = T * math.sin(a)
        else:
            gain = Q * pack.fin_gain[i]
            d = 0.0 if gain <= 0.0 else phi[j] * s[j] / gain
            d = min(max(d, pack.act_min[i]), pack.act_max[i])
            out_delta[i - n_prop] = d
            out_f[j] = gain * d
    for r in range(3):
        acc = 0.0
        for j in range(n):
            acc += B[r, j] * out_f[j]
        out_tau[r] = acc
    return status
