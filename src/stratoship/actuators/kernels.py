"""Compiled allocation: the algorithm of :mod:`stratoship.actuators.allocation` in numba.

:func:`allocate_lane` is one call for one airship: scalar loops over the arrays of an
:class:`~stratoship.actuators.allocation.AllocationPack` and an
:class:`~stratoship.actuators.allocation.AllocationWorkspace` built once (nothing is
allocated inside), writing the commands into the caller's arrays. The tests hold it equal
to the NumPy reference :func:`stratoship.actuators.allocation.allocate`.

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
        The normalised effectiveness and the pseudo-inverse's elimination are then kept in
        ``ws`` from the first call (the same numbers, not computed again).

    Returns
    -------
    int
        0 exact, 1 saturated, 2 the active-set iteration limit was reached.
    """
    B = pack.B
    n = B.shape[1]
    n_act = pack.act_kind.shape[0]
    n_con = pack.con_h.shape[0]
    A, s, phi, w, H, K, x = ws.A, ws.s, ws.phi, ws.w, ws.H, ws.K, ws.x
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
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for j in range(n):
                    acc += A[r, j] * A[c, j] / w[j]
                K[r, c] = acc
        ready[1] = 1 if _eliminate3(K, ws.LU, ws.piv, _PIVOT_TOL) else 0
        ready[0] = 1 if fixed else 0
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
        # 2. WLS by a primal active set from phi = 0
        for k in range(n_con):
            ws.in_set[k] = 0
        gamma = pack.gamma
        for i in range(n):
            for j in range(n):
                acc = A[0, i] * A[0, j] + A[1, i] * A[1, j] + A[2, i] * A[2, j]
                H[i, j] = gamma * acc
            H[i, i] += w[i]
            # the linear term c = -gamma A^T b, kept in grad
            ws.grad[i] = -gamma * (A[0, i] * b0 + A[1, i] * b1 + A[2, i] * b2)
            phi[i] = 0.0
        m = 0
        status = _MAX_ITER
        limit = 4 * (n_con + n) + 20
        for _ in range(limit):
            size = n + m
            for i in range(size):
                for j in range(size + 1):
                    K[i, j] = 0.0
            for i in range(n):
                for j in range(n):
                    K[i, j] = H[i, j]
                K[i, size] = -ws.grad[i]
            for q in range(m):
                k = ws.work_list[q]
                j1 = pack.con_j1[k]
                j2 = pack.con_j2[k]
                K[n + q, j1] += pack.con_g1[k]
                K[n + q, j2] += pack.con_g2[k]
                K[j1, n + q] += pack.con_g1[k]
                K[j2, n + q] += pack.con_g2[k]
                K[n + q, size] = pack.con_h[k]
            if not _gauss(K, size, x, 0.0):
                m -= 1
                ws.in_set[ws.work_list[m]] = 0
                continue
            pmax = 0.0
            for j in range(n):
                ws.p[j] = x[j] - phi[j]
                if abs(ws.p[j]) > pmax:
                    pmax = abs(ws.p[j])
            if pmax <= _STEP_TOL:
                if m == 0:
                    status = _SATURATED
                    break
                qmin = 0
                big = 0.0
                for q in range(m):
                    if abs(x[n + q]) > big:
                        big = abs(x[n + q])
                    if x[n + q] < x[n + qmin]:
                        qmin = q
                if x[n + qmin] >= -_STEP_TOL * (1.0 + big):
                    status = _SATURATED
                    break
                ws.in_set[ws.work_list[qmin]] = 0
                for q in range(qmin, m - 1):
                    ws.work_list[q] = ws.work_list[q + 1]
                m -= 1
                continue
            step = 1.0
            block = -1
            for k in range(n_con):
                if ws.enabled[k] == 0 or ws.in_set[k] == 1:
                    continue
                gp = _con_dot(pack, k, ws.p)
                if gp > 1e-14:
                    room = (pack.con_h[k] - _con_dot(pack, k, phi)) / gp
                    if room < step:
                        step = room if room > 0.0 else 0.0
                        block = k
            for j in range(n):
                phi[j] += step * ws.p[j]
            if block >= 0:
                ws.work_list[m] = block
                ws.in_set[block] = 1
                m += 1
        # 3. polish: min phi^T W phi s.t. A phi = b, G_W phi = h_W; not tried where the
        # optimum's residual proves it would fail (the same result; 3 % of a saturated call)
        futile = status == _SATURATED and _polish_futile(pack, A, w, phi, b0, b1, b2, gamma)
        if not futile:
            size = n + 3 + m
            for i in range(size):
                for j in range(size + 1):
                    K[i, j] = 0.0
            for j in range(n):
                K[j, j] = w[j]
                for r in range(3):
                    K[j, n + r] = A[r, j]
                    K[n + r, j] = A[r, j]
            K[n, size] = b0
            K[n + 1, size] = b1
            K[n + 2, size] = b2
            for q in range(m):
                k = ws.work_list[q]
                j1 = pack.con_j1[k]
                j2 = pack.con_j2[k]
                K[n + 3 + q, j1] += pack.con_g1[k]
                K[n + 3 + q, j2] += pack.con_g2[k]
                K[j1, n + 3 + q] += pack.con_g1[k]
                K[j2, n + 3 + q] += pack.con_g2[k]
                K[n + 3 + q, size] = pack.con_h[k]
            if _gauss(K, size, x, _PIVOT_TOL) and _feasible(pack, ws, x):
                bmax = max(1.0, abs(b0), abs(b1), abs(b2))
                ok = True
                for r in range(3):
                    acc = 0.0
                    for j in range(n):
                        acc += A[r, j] * x[j]
                    br = b0 if r == 0 else (b1 if r == 1 else b2)
                    if abs(acc - br) > 1e-9 * bmax:
                        ok = False
                if ok:
                    for j in range(n):
                        phi[j] = x[j]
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
