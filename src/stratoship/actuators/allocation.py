"""Control allocation: from the law's ``tau = [X, Y, N]`` to propeller and fin commands.

The method (Fossen 2021, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
2nd ed., ch. 11.2; Johansen & Fossen, "Control allocation - a survey", Automatica 49(5),
2013, sec. 2.2; Härkegård, "Efficient active set algorithms for solving constrained least
squares problems in aircraft control allocation", IEEE CDC 2002):

1. **Extended thrust formulation.** Each vectored propeller contributes two force
   components ``(f_x, f_y)``, a fixed one its thrust ``T`` along ``(cos a, sin a)``, a fin
   its side force. ``tau = B f`` with ``B`` the 3 x n effectiveness matrix, columns
   ``[1, 0, -y]`` and ``[0, 1, x]`` (vectored), ``[cos a, sin a, x sin a - y cos a]``
   (fixed), ``[0, 1, x_f]`` (fin): the moment of a force at ``(x, y)`` is ``x f_y - y f_x``.
2. **Weighted pseudo-inverse.** ``f = W^-1 B^T (B W^-1 B^T)^-1 tau``, the least-weighted-
   effort allocation that meets tau exactly. ``W = diag(w_i / s_i^2)``, ``s_i`` the
   variable's capacity (``T_max``, or a fin's ``Q S C_L_delta delta_max``) and ``w_i`` the
   actuator's ``weight``: each actuator pays for the fraction of its capacity it uses. If
   it respects every limit, it is the answer (``saturated = False``, ``B f = tau`` to
   rounding).
3. **Saturation with redistribution: weighted least squares by an active-set method.**
   Otherwise the allocation solves the convex quadratic programme::

       min_f  ||Q_tau^(1/2) (B f - tau)||^2 gamma + ||W^(1/2) f||^2   s.t.  G f <= h

   (Härkegård's WLS form; gamma = 1e6 in capacity-normalised units, so the residual is
   minimal to about 1e-6 of the effort term) with a primal active-set method
   (Nocedal & Wright, *Numerical Optimization*, 2nd ed., alg. 16.3) started at ``f = 0``.
   Every actuator keeps its limits while the residual is redistributed to the others. A
   final step re-solves the exact problem on the active set found (``min f^T W f`` s.t.
   ``B f = tau`` and the active constraints as equalities); when that is feasible the
   demand was met exactly after redistribution and ``saturated = False``.

The residual weight is ``Q_tau = diag(1/T_ref^2, 1/T_ref^2, 1/(T_ref L_ref)^2)``, ``T_ref``
the largest ``T_max`` and ``L_ref`` the largest actuator arm: a moment counts as the force
at the longest arm that would make it.

**How the limits enter.** A fixed propeller and a fin are boxes (``T_min <= T <= T_max``,
``|delta| <= delta_max``). A vectored propeller's set ``{T (cos a, sin a)}`` is a disk (full
swivel) or a sector ``a in [a_min, a_max]`` of radius ``T_max`` plus, if reversible, the
opposite sector of radius ``|T_min|``. The allocator uses a convex polygon inside it: the
inscribed polygon of the disk or of the sector with chords of at most 15 degrees (a vertex
at every multiple of 15 degrees of a full swivel, so full thrust along and across the body
axes, at most 1 - cos(7.5 deg) = 0.86 % less between vertices) and the sector's radial
edges. The two sectors of a reversible propeller are not convex together: each call picks
the one (lobe) that holds the propeller's pseudo-inverse force. A sector wider than pi is
used as the half-disk centred on its range (convex; the rest of the range is not used).
So every command respects ``T_min <= T <= T_max``, ``|f| <= T_max`` and the angle limits.

**Rate-aware allocation** (what the engine does at each sample, :func:`allocate_rate_aware`).
A propeller swivels at a finite rate (0.17 rad/s for ``haps20``), so the angles of a
static allocation may be seconds away; thrust commanded along an angle the propeller does
not have yet is delivered along the one it has, and can push the wrong way. So each sample
allocates twice (the rate-constrained, "sequential" scheme of Johansen & Fossen 2013,
sec. 2.3, with the angle's dynamics as the constraint):

1. **Where the angles should go.** The static allocation above gives every vectored
   propeller the angle it should have; that is the swivel's command (a full-swivel
   propeller turns the short way round: its angle state is continuous, not wrapped).
2. **What the thrusts can do now.** Each propeller's angle over the coming sample is
   predicted from its servo (the exact lag-and-slew step of
   :func:`stratoship.actuators.dynamics.lag_rate_step`, averaged over the sample:
   :func:`mean_angles`), and the thrusts are allocated with every propeller held at that
   angle (:func:`angle_pack`, :func:`set_angles`: a fixed propeller each, a box
   ``T_min <= T <= T_max``). The thrust commands, the fins, the residual and the saturation
   flag are this second allocation's.

When the angles already are where step 1 puts them, step 2 is step 1's problem again and
gives its thrusts; while a propeller swivels, the others make up what it cannot, and the
residual says what nobody can.

Two implementations of the same algorithm: :func:`allocate` (plain NumPy, the reference:
the full KKT system solved at every iteration) and
:func:`stratoship.actuators.kernels.allocate_lane` (numba, scalar loops on preallocated
arrays, for the engine's lanes: the active set in its range-space form, started from the
lane's last optimum; its module doc); :func:`allocation_pack` and
:func:`allocation_workspace` build their arrays once per layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt

from stratoship.actuators.dynamics import DynamicsPack, lag_rate_step_scalar
from stratoship.actuators.layout import ActuatorLayout, Fin, FixedPropeller, VectoredPropeller

__all__ = [
    "GAMMA",
    "KIND_FIN",
    "KIND_FIXED",
    "KIND_VECTORED",
    "Allocation",
    "AllocationPack",
    "AllocationWorkspace",
    "allocate",
    "allocate_rate_aware",
    "allocation_pack",
    "allocation_workspace",
    "angle_pack",
    "effectiveness",
    "mean_angles",
    "polygon_constraints",
    "set_angles",
    "swivel_commands",
    "wrapped_angles",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Weight of the residual against the effort in the saturated problem (normalised units).
GAMMA: Final = 1e6
#: Largest chord of a vectored propeller's polygon, rad (15 degrees).
CHORD: Final = math.pi / 12.0
KIND_FIXED: Final = 0
KIND_VECTORED: Final = 1
KIND_FIN: Final = 2
#: Constraint groups: always on, a vectored propeller's forward lobe, its reverse lobe.
LOBE_ALWAYS: Final = 0
LOBE_FORWARD: Final = 1
LOBE_REVERSE: Final = 2
#: Status codes of an allocation.
EXACT: Final = 0
SATURATED: Final = 1
MAX_ITER: Final = 2

#: Feasibility tolerance in capacity-normalised units.
FEAS_TOL: Final = 1e-11
#: A step below this is zero (normalised units; the solves of the saturated problem have
#: condition numbers near gamma, so their rounding is about 1e-10), and a multiplier
#: below this times the largest is zero.
STEP_TOL: Final = 1e-9
#: Relative pivot below which a linear system is taken as singular.
PIVOT_TOL: Final = 1e-11


class AllocationPack(NamedTuple):
    """A layout packed for allocation (built once by :func:`allocation_pack`).

    ``n`` variables, ``n_act = n_propellers + n_fins`` actuators, ``n_con`` constraints.

    Attributes
    ----------
    B : numpy.ndarray, shape (3, n)
        Effectiveness per unit force: rows X (N/N), Y (N/N), N (N m / N = m).
    cap_const, cap_per_Q : numpy.ndarray, shape (n,)
        The capacity ``s_j = cap_const + cap_per_Q * Q`` of each variable: ``T_max`` (N) for
        a propeller; ``S C_L_delta delta_max`` (m^2) times the dynamic pressure for a fin.
    weight : numpy.ndarray, shape (n,)
        Allocation weight of the variable's actuator.
    var_owner : numpy.ndarray of int64, shape (n,)
        The actuator of each variable.
    act_kind, act_var : numpy.ndarray of int64, shape (n_act,)
        0 fixed, 1 vectored, 2 fin; the first variable of the actuator.
    act_centre, act_half : numpy.ndarray, shape (n_act,)
        Centre and half-width of a vectored propeller's range, rad (fixed: its angle, 0).
    act_min, act_max : numpy.ndarray, shape (n_act,)
        Angle limits, rad (a fin: -delta_max, delta_max).
    act_full, act_rev : numpy.ndarray of int64, shape (n_act,)
        1 for a full-swivel propeller; 1 for a reversible one.
    T_min, T_max : numpy.ndarray, shape (n_act,)
        Thrust limits, N (a fin: 0).
    fin_gain : numpy.ndarray, shape (n_act,)
        ``S C_L_delta`` of a fin, m^2/rad (0 for a propeller).
    con_j1, con_j2 : numpy.ndarray of int64, shape (n_con,)
        The variables of each constraint ``g1 phi_j1 + g2 phi_j2 <= h`` (capacity-normalised
        ``phi = f / s``).
    con_g1, con_g2, con_h : numpy.ndarray, shape (n_con,)
    con_lobe, con_owner : numpy.ndarray of int64, shape (n_con,)
        0 always on, 1 forward lobe, 2 reverse lobe; the actuator.
    tau_scale : numpy.ndarray, shape (3,)
        ``[T_ref, T_ref, T_ref L_ref]`` (N, N, N m): ``Q_tau = diag(1 / tau_scale^2)``.
    gamma : float
        :data:`GAMMA`.
    """

    B: FloatArray
    cap_const: FloatArray
    cap_per_Q: FloatArray
    weight: FloatArray
    var_owner: IntArray
    act_kind: IntArray
    act_var: IntArray
    act_centre: FloatArray
    act_half: FloatArray
    act_min: FloatArray
    act_max: FloatArray
    act_full: IntArray
    act_rev: IntArray
    T_min: FloatArray
    T_max: FloatArray
    fin_gain: FloatArray
    con_j1: IntArray
    con_j2: IntArray
    con_g1: FloatArray
    con_g2: FloatArray
    con_h: FloatArray
    con_lobe: IntArray
    con_owner: IntArray
    tau_scale: FloatArray
    gamma: float


class AllocationWorkspace(NamedTuple):
    """Scratch arrays of :func:`stratoship.actuators.kernels.allocate_lane` (one per lane).

    Attributes
    ----------
    A : numpy.ndarray, shape (3, n)
        Normalised effectiveness of the call.
    s, phi, p, grad, w : numpy.ndarray, shape (n,)
        Capacities, the iterate, the step, the gradient, the weights.
    H : numpy.ndarray, shape (n, n)
    K : numpy.ndarray, shape (2 n + 3, 2 n + 4)
        Augmented KKT matrix.
    x : numpy.ndarray, shape (2 n + 3,)
        Its solution.
    enabled, in_set : numpy.ndarray of int64, shape (n_con,)
    work_list : numpy.ndarray of int64, shape (n,)
        The working set.
    lobe : numpy.ndarray of int64, shape (n_act,)
        The lobe chosen for each actuator.
    LU : numpy.ndarray, shape (3, 3)
        The pseudo-inverse's 3 x 3 system ``A W^-1 A^T`` eliminated: its upper triangle and,
        below it, the multipliers of each column.
    piv : numpy.ndarray of int64, shape (3,)
        The row each column's pivot came from.
    ready : numpy.ndarray of int64, shape (4,)
        ``ready[:2]``: ``[1, ok]`` once a layout whose ``A`` never changes (no fins) has its
        elimination kept here (``ok``: it had no zero pivot); ``[0, 0]`` before.
        ``ready[2]``: 1 once ``enabled`` is known to hold every constraint for good (a pack
        with no constraint tied to a lobe, which is every pack without a reversible vectored
        propeller), 2 once the pack is known to have lobes (``enabled`` chosen per call), 0
        before the first call. ``ready[3]``: 1 once such a layout has the Cholesky factor of
        its ``H`` (and the constraints' ``UG``, ``VG`` as far as ``have`` says) kept here.
    L_H : numpy.ndarray, shape (n, n)
        The active set's Hessian ``H = gamma A^T A + W`` factored, ``H = L_H L_H^T`` (lower).
    y0 : numpy.ndarray, shape (n,)
        The unconstrained WLS optimum ``-H^-1 c`` of the call.
    UG, VG : numpy.ndarray, shape (n_con, n)
        Constraint ``k``'s normal ``g_k`` transformed: ``UG[k] = L_H^-1 g_k`` and
        ``VG[k] = H^-1 g_k``, computed when ``k`` first enters the working set.
    have : numpy.ndarray of int64, shape (n_con,)
        1 where ``UG[k]`` and ``VG[k]`` hold the present ``H``'s.
    S : numpy.ndarray, shape (n, n)
        The working set's Gram matrix ``G_W H^-1 G_W^T`` (rows and columns in the order of
        ``work_list``).

    A workspace serves the pack it was made for (:func:`allocation_workspace`).
    """

    A: FloatArray
    s: FloatArray
    phi: FloatArray
    p: FloatArray
    grad: FloatArray
    w: FloatArray
    H: FloatArray
    K: FloatArray
    x: FloatArray
    enabled: IntArray
    in_set: IntArray
    work_list: IntArray
    lobe: IntArray
    LU: FloatArray
    piv: IntArray
    ready: IntArray
    L_H: FloatArray
    y0: FloatArray
    UG: FloatArray
    VG: FloatArray
    have: IntArray
    S: FloatArray


def _sector(
    centre: float, half: float, radius: float, full: bool
) -> list[tuple[float, float, float]]:
    """Half-planes ``g1 phi_x + g2 phi_y <= h`` of the polygon inscribed in a sector or disk."""
    out: list[tuple[float, float, float]] = []
    if full:
        n = round(2.0 * math.pi / CHORD)
        d = 2.0 * math.pi / n
        for k in range(n):
            m = (k + 0.5) * d
            out.append((math.cos(m), math.sin(m), radius * math.cos(d / 2.0)))
        return out
    h = min(half, math.pi / 2.0)
    a1, a2 = centre - h, centre + h
    n = max(1, math.ceil(2.0 * h / CHORD - 1e-9))
    d = 2.0 * h / n
    for k in range(n):
        m = a1 + (k + 0.5) * d
        out.append((math.cos(m), math.sin(m), radius * math.cos(d / 2.0)))
    out.append((math.sin(a1), -math.cos(a1), 0.0))  # f counter-clockwise of a1
    if h < math.pi / 2.0 - 1e-12:  # a half-disk has one straight edge
        out.append((-math.sin(a2), math.cos(a2), 0.0))  # f clockwise of a2
    return out


def allocation_pack(layout: ActuatorLayout) -> AllocationPack:
    """Pack a layout for :func:`allocate` and the compiled kernel.

    Parameters
    ----------
    layout : ActuatorLayout

    Returns
    -------
    AllocationPack
    """
    actuators: list[FixedPropeller | VectoredPropeller | Fin] = [*layout.propellers, *layout.fins]
    n_act = len(actuators)
    cols: list[list[float]] = []
    cap_const: list[float] = []
    cap_per_Q: list[float] = []
    weight: list[float] = []
    owner: list[int] = []
    kind = np.zeros(n_act, dtype=np.int64)
    first = np.zeros(n_act, dtype=np.int64)
    centre = np.zeros(n_act)
    half = np.zeros(n_act)
    amin = np.zeros(n_act)
    amax = np.zeros(n_act)
    full = np.zeros(n_act, dtype=np.int64)
    rev = np.zeros(n_act, dtype=np.int64)
    T_min = np.zeros(n_act)
    T_max = np.zeros(n_act)
    fin_gain = np.zeros(n_act)
    cons: list[tuple[int, int, float, float, float, int, int]] = []
    for i, a in enumerate(actuators):
        j = len(cols)
        first[i] = j
        if isinstance(a, VectoredPropeller):
            kind[i] = KIND_VECTORED
            cols += [[1.0, 0.0, -a.y], [0.0, 1.0, a.x]]
            cap_const += [a.T_max, a.T_max]
            cap_per_Q += [0.0, 0.0]
            weight += [a.weight, a.weight]
            owner += [i, i]
            centre[i] = 0.5 * (a.angle_min + a.angle_max)
            half[i] = 0.5 * (a.angle_max - a.angle_min)
            amin[i], amax[i] = a.angle_min, a.angle_max
            full[i] = int(a.full_swivel)
            rev[i] = int(a.reversible and not a.full_swivel)
            T_min[i], T_max[i] = a.T_min, a.T_max
            fwd = LOBE_ALWAYS if full[i] or not rev[i] else LOBE_FORWARD
            for g1, g2, h in _sector(centre[i], half[i], 1.0, bool(full[i])):
                cons.append((j, j + 1, g1, g2, h, fwd, i))
            if rev[i]:
                back = centre[i] + math.pi
                for g1, g2, h in _sector(back, half[i], -a.T_min / a.T_max, False):
                    cons.append((j, j + 1, g1, g2, h, LOBE_REVERSE, i))
        elif isinstance(a, FixedPropeller):
            kind[i] = KIND_FIXED
            c, s = math.cos(a.angle), math.sin(a.angle)
            cols.append([c, s, a.x * s - a.y * c])
            cap_const.append(a.T_max)
            cap_per_Q.append(0.0)
            weight.append(a.weight)
            owner.append(i)
            centre[i] = amin[i] = amax[i] = a.angle
            T_min[i], T_max[i] = a.T_min, a.T_max
            rev[i] = int(a.reversible)
            cons.append((j, j, 1.0, 0.0, 1.0, LOBE_ALWAYS, i))
            cons.append((j, j, -1.0, 0.0, -a.T_min / a.T_max, LOBE_ALWAYS, i))
        else:
            kind[i] = KIND_FIN
            cols.append([0.0, 1.0, a.x])
            cap_const.append(0.0)
            cap_per_Q.append(a.area * a.C_L_delta * a.delta_max)
            weight.append(a.weight)
            owner.append(i)
            amin[i], amax[i] = -a.delta_max, a.delta_max
            fin_gain[i] = a.area * a.C_L_delta
            cons.append((j, j, 1.0, 0.0, 1.0, LOBE_ALWAYS, i))
            cons.append((j, j, -1.0, 0.0, 1.0, LOBE_ALWAYS, i))
    B = np.array(cols, dtype=np.float64).T.copy()
    props = layout.propellers
    T_ref = max((p.T_max for p in props), default=1.0)
    arms = [math.hypot(p.x, p.y) for p in props] + [abs(f.x) for f in layout.fins]
    L_ref = max(1.0, *arms)
    con = list(zip(*cons, strict=True))
    return AllocationPack(
        B=B,
        cap_const=np.array(cap_const),
        cap_per_Q=np.array(cap_per_Q),
        weight=np.array(weight),
        var_owner=np.array(owner, dtype=np.int64),
        act_kind=kind,
        act_var=first,
        act_centre=centre,
        act_half=half,
        act_min=amin,
        act_max=amax,
        act_full=full,
        act_rev=rev,
        T_min=T_min,
        T_max=T_max,
        fin_gain=fin_gain,
        con_j1=np.array(con[0], dtype=np.int64),
        con_j2=np.array(con[1], dtype=np.int64),
        con_g1=np.array(con[2], dtype=np.float64),
        con_g2=np.array(con[3], dtype=np.float64),
        con_h=np.array(con[4], dtype=np.float64),
        con_lobe=np.array(con[5], dtype=np.int64),
        con_owner=np.array(con[6], dtype=np.int64),
        tau_scale=np.array([T_ref, T_ref, T_ref * L_ref]),
        gamma=GAMMA,
    )


def angle_pack(pack: AllocationPack) -> AllocationPack:
    """The layout with every vectored propeller held at an angle (step 2 of the module doc).

    A vectored propeller becomes a fixed one: one variable, its thrust ``T``, in the box
    ``T_min <= T <= T_max``, along an angle :func:`set_angles` writes before each call
    (initially the centre of its range). Fixed propellers and fins are as in ``pack``.

    Parameters
    ----------
    pack : AllocationPack
        From :func:`allocation_pack`.

    Returns
    -------
    AllocationPack
        Its own arrays (``B`` and ``act_centre`` are rewritten by :func:`set_angles`).
    """
    n_act = pack.act_kind.shape[0]
    cols: list[list[float]] = []
    cap_const: list[float] = []
    cap_per_Q: list[float] = []
    weight: list[float] = []
    owner: list[int] = []
    kind = np.zeros(n_act, dtype=np.int64)
    first = np.zeros(n_act, dtype=np.int64)
    cons: list[tuple[int, int, float, float, float, int, int]] = []
    centre = pack.act_centre.copy()
    amin = pack.act_min.copy()
    amax = pack.act_max.copy()
    rev = pack.act_rev.copy()
    for i in range(n_act):
        j0 = int(pack.act_var[i])
        j = len(cols)
        first[i] = j
        owner.append(i)
        if pack.act_kind[i] == KIND_VECTORED:
            kind[i] = KIND_FIXED
            x, y = float(pack.B[2, j0 + 1]), float(-pack.B[2, j0])  # columns [1,0,-y], [0,1,x]
            c, s = math.cos(centre[i]), math.sin(centre[i])
            cols.append([c, s, x * s - y * c])
            cap_const.append(float(pack.T_max[i]))
            cap_per_Q.append(0.0)
            weight.append(float(pack.weight[j0]))
            amin[i] = amax[i] = centre[i]
            rev[i] = int(pack.T_min[i] < 0.0)
            cons.append((j, j, 1.0, 0.0, 1.0, LOBE_ALWAYS, i))
            cons.append((j, j, -1.0, 0.0, -float(pack.T_min[i] / pack.T_max[i]), LOBE_ALWAYS, i))
        else:
            kind[i] = pack.act_kind[i]
            cols.append([float(v) for v in pack.B[:, j0]])
            cap_const.append(float(pack.cap_const[j0]))
            cap_per_Q.append(float(pack.cap_per_Q[j0]))
            weight.append(float(pack.weight[j0]))
            for k in np.flatnonzero(pack.con_owner == i):
                cons.append((j, j, float(pack.con_g1[k]), float(pack.con_g2[k]),
                             float(pack.con_h[k]), LOBE_ALWAYS, i))  # fmt: skip
    con = list(zip(*cons, strict=True)) if cons else [()] * 7
    return AllocationPack(
        B=np.array(cols, dtype=np.float64).reshape(len(cols), 3).T.copy(),
        cap_const=np.array(cap_const, dtype=np.float64),
        cap_per_Q=np.array(cap_per_Q, dtype=np.float64),
        weight=np.array(weight, dtype=np.float64),
        var_owner=np.array(owner, dtype=np.int64),
        act_kind=kind,
        act_var=first,
        act_centre=centre,
        act_half=np.zeros(n_act),
        act_min=amin,
        act_max=amax,
        act_full=np.zeros(n_act, dtype=np.int64),
        act_rev=rev,
        T_min=pack.T_min.copy(),
        T_max=pack.T_max.copy(),
        fin_gain=pack.fin_gain.copy(),
        con_j1=np.array(con[0], dtype=np.int64),
        con_j2=np.array(con[1], dtype=np.int64),
        con_g1=np.array(con[2], dtype=np.float64),
        con_g2=np.array(con[3], dtype=np.float64),
        con_h=np.array(con[4], dtype=np.float64),
        con_lobe=np.array(con[5], dtype=np.int64),
        con_owner=np.array(con[6], dtype=np.int64),
        tau_scale=pack.tau_scale.copy(),
        gamma=pack.gamma,
    )


def set_angles(apack: AllocationPack, x: FloatArray, y: FloatArray, angles: npt.ArrayLike) -> None:
    """Hold the propellers of an :func:`angle_pack` at ``angles`` (in place).

    Parameters
    ----------
    apack : AllocationPack
        From :func:`angle_pack` (its ``B`` and ``act_centre`` are written).
    x, y : numpy.ndarray, shape (n_propellers,)
        The propellers' positions, m (body axes).
    angles : array_like, shape (n_propellers,)
        Their angles, rad.
    """
    a = np.asarray(angles, dtype=np.float64)
    for i in range(a.shape[0]):
        j = apack.act_var[i]
        c, s = math.cos(a[i]), math.sin(a[i])
        apack.B[0, j] = c
        apack.B[1, j] = s
        apack.B[2, j] = x[i] * s - y[i] * c
        apack.act_centre[i] = a[i]


def mean_angles(
    angle: npt.ArrayLike, command: npt.ArrayLike, dt: float, tau: npt.ArrayLike,
    slew: npt.ArrayLike,
) -> FloatArray:  # fmt: skip
    """The propellers' predicted mean angles over a sample (step 2 of the module doc).

    ``(alpha + alpha(dt)) / 2`` with ``alpha(dt)`` the exact lag-and-slew step
    (:func:`stratoship.actuators.dynamics.lag_rate_step_scalar`) from ``angle`` towards
    ``command``.

    Parameters
    ----------
    angle, command : array_like, shape (n_propellers,)
        Present angles and the swivels' commands, rad.
    dt : float
        The sample, s.
    tau, slew : array_like, shape (n_propellers,)
        Swivel time constants (s) and slew-rate limits (rad/s; 0: the angle is fixed).

    Returns
    -------
    numpy.ndarray, shape (n_propellers,)
        rad.
    """
    a = np.asarray(angle, dtype=np.float64)
    cmd = np.asarray(command, dtype=np.float64)
    tau_v = np.asarray(tau, dtype=np.float64)
    slew_v = np.asarray(slew, dtype=np.float64)
    out = np.empty_like(a)
    for i in range(a.shape[0]):
        nxt = lag_rate_step_scalar.py_func(a[i], cmd[i], dt, tau_v[i], slew_v[i])
        out[i] = 0.5 * (a[i] + nxt)
    return out


def swivel_commands(pack: AllocationPack, angle: npt.ArrayLike, target: npt.ArrayLike,
                    alpha_min: npt.ArrayLike, alpha_max: npt.ArrayLike) -> FloatArray:  # fmt: skip
    """The swivels' commands: the static allocation's angles, reached the short way round.

    A full-swivel propeller's angle state is continuous: its command is the angle equal to
    ``target`` modulo 2 pi nearest the present one. Others are clipped to their limits.

    Parameters
    ----------
    pack : AllocationPack
    angle, target : array_like, shape (n_propellers,)
        Present angles and the static allocation's, rad.
    alpha_min, alpha_max : array_like, shape (n_propellers,)
        Angle limits, rad (infinite for a full swivel).

    Returns
    -------
    numpy.ndarray, shape (n_propellers,)
        rad.
    """
    a = np.asarray(angle, dtype=np.float64)
    tgt = np.asarray(target, dtype=np.float64)
    lo = np.asarray(alpha_min, dtype=np.float64)
    hi = np.asarray(alpha_max, dtype=np.float64)
    out = np.empty_like(a)
    for i in range(a.shape[0]):
        if pack.act_full[i] == 1:
            d = tgt[i] - a[i]
            out[i] = a[i] + (d - 2.0 * math.pi * np.round(d / (2.0 * math.pi)))
        else:
            out[i] = min(max(tgt[i], lo[i]), hi[i])
    return out


def wrapped_angles(pack: AllocationPack, angle: npt.ArrayLike) -> FloatArray:
    """Present angles as the static allocation reads them: a full swivel's in [-pi, pi]."""
    a = np.asarray(angle, dtype=np.float64).copy()
    for i in range(a.shape[0]):
        if pack.act_full[i] == 1:
            a[i] = a[i] - 2.0 * math.pi * np.round(a[i] / (2.0 * math.pi))
    return a


def allocation_workspace(pack: AllocationPack) -> AllocationWorkspace:
    """Allocate the scratch arrays of one lane of the compiled allocator.

    Parameters
    ----------
    pack : AllocationPack

    Returns
    -------
    AllocationWorkspace
    """
    n = pack.B.shape[1]
    m = 2 * n + 3
    n_con = pack.con_h.shape[0]
    return AllocationWorkspace(
        A=np.zeros((3, n)),
        s=np.zeros(n),
        phi=np.zeros(n),
        p=np.zeros(n),
        grad=np.zeros(n),
        w=np.zeros(n),
        H=np.zeros((n, n)),
        K=np.zeros((m, m + 1)),
        x=np.zeros(m),
        enabled=np.zeros(n_con, dtype=np.int64),
        in_set=np.zeros(n_con, dtype=np.int64),
        work_list=np.zeros(max(n, 1), dtype=np.int64),
        lobe=np.zeros(pack.act_kind.shape[0], dtype=np.int64),
        LU=np.zeros((3, 3)),
        piv=np.zeros(3, dtype=np.int64),
        ready=np.zeros(4, dtype=np.int64),
        L_H=np.zeros((n, n)),
        y0=np.zeros(n),
        UG=np.zeros((n_con, n)),
        VG=np.zeros((n_con, n)),
        have=np.zeros(n_con, dtype=np.int64),
        S=np.zeros((max(n, 1), max(n, 1))),
    )


def effectiveness(layout: ActuatorLayout) -> FloatArray:
    """The effectiveness matrix ``B`` of the extended thrust formulation.

    Parameters
    ----------
    layout : ActuatorLayout

    Returns
    -------
    numpy.ndarray, shape (3, n)
        ``tau = B f``: rows X (N per N), Y (N per N), N (m).
    """
    return allocation_pack(layout).B


def polygon_constraints(
    pack: AllocationPack, Q: float, lobes: npt.ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """The allocation's linear constraints ``G f <= h`` in physical units (for checks).

    Parameters
    ----------
    pack : AllocationPack
    Q : float
        Dynamic pressure at the fins, Pa.
    lobes : array_like of int, shape (n_act,), optional
        The lobe of each actuator (1 forward, 2 reverse); default forward.

    Returns
    -------
    G : numpy.ndarray, shape (n_on, n)
    h : numpy.ndarray, shape (n_on,)
        The constraints that are on, with a variable of capacity 0 fixed by ``f_j = 0``.
    """
    n = pack.B.shape[1]
    s = pack.cap_const + pack.cap_per_Q * Q
    lobe = (
        np.ones(pack.act_kind.shape[0], dtype=np.int64)
        if lobes is None
        else np.asarray(lobes, dtype=np.int64)
    )
    rows: list[FloatArray] = []
    rhs: list[float] = []
    for k in range(pack.con_h.shape[0]):
        lk = pack.con_lobe[k]
        if lk != LOBE_ALWAYS and lk != lobe[pack.con_owner[k]]:
            continue
        g = np.zeros(n)
        j1, j2 = pack.con_j1[k], pack.con_j2[k]
        if s[j1] > 0.0:
            g[j1] += pack.con_g1[k] / s[j1]
        if s[j2] > 0.0:
            g[j2] += pack.con_g2[k] / s[j2]
        rows.append(g)
        rhs.append(float(pack.con_h[k]))
    for j in range(n):
        if s[j] <= 0.0:
            for sign in (1.0, -1.0):
                g = np.zeros(n)
                g[j] = sign
                rows.append(g)
                rhs.append(0.0)
    return np.array(rows), np.array(rhs)


# ----------------------------------------------------------------- the NumPy reference


@dataclass(frozen=True, slots=True)
class Allocation:
    """What :func:`allocate` returns.

    Attributes
    ----------
    f : numpy.ndarray, shape (n,)
        The allocated forces (N): ``(f_x, f_y)`` per vectored propeller, ``T`` per fixed
        one, the side force per fin, in layout order.
    thrust : numpy.ndarray, shape (n_propellers,)
        Thrust commands, N (signed; ``T_min <= T <= T_max``).
    angle : numpy.ndarray, shape (n_propellers,)
        Angle commands, rad (a fixed propeller's own angle).
    delta : numpy.ndarray, shape (n_fins,)
        Fin deflections, rad.
    tau : numpy.ndarray, shape (3,)
        What the commands deliver, ``B f`` (N, N, N m).
    residual : numpy.ndarray, shape (3,)
        ``tau_demanded - B f`` (N, N, N m).
    saturated : bool
        The demand was not met exactly (a limit kept the residual from zero).
    status : int
        0 exact, 1 saturated, 2 the active-set method stopped at its iteration limit
        (the commands still respect every limit).
    """

    f: FloatArray
    thrust: FloatArray
    angle: FloatArray
    delta: FloatArray
    tau: FloatArray
    residual: FloatArray
    saturated: bool
    status: int


def _enabled(pack: AllocationPack, lobe: IntArray) -> npt.NDArray[np.bool_]:
    on = pack.con_lobe == LOBE_ALWAYS
    own = lobe[pack.con_owner]
    result: npt.NDArray[np.bool_] = on | (pack.con_lobe == own)
    return result


def _constraint_matrix(pack: AllocationPack) -> FloatArray:
    n = pack.B.shape[1]
    G = np.zeros((pack.con_h.shape[0], n))
    for k in range(G.shape[0]):
        G[k, pack.con_j1[k]] += pack.con_g1[k]
        G[k, pack.con_j2[k]] += pack.con_g2[k]
    return G


def _solve(K: FloatArray, r: FloatArray) -> FloatArray | None:
    """Solve ``K x = r``, or None if ``K`` is singular to :data:`PIVOT_TOL`."""
    sv = np.linalg.svd(K, compute_uv=False)
    if sv[-1] <= PIVOT_TOL * sv[0]:
        return None
    x: FloatArray = np.asarray(np.linalg.solve(K, r), dtype=np.float64)
    return x


def _decode(
    pack: AllocationPack,
    f: FloatArray,
    lobe: IntArray,
    Q: float,
    alpha_prev: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Actuator commands from the forces; returns (f, thrust, angle, delta) consistent."""
    kinds = pack.act_kind
    n_prop = int(np.sum(kinds != KIND_FIN))
    thrust = np.zeros(n_prop)
    angle = np.zeros(n_prop)
    delta = np.zeros(kinds.shape[0] - n_prop)
    out = f.copy()
    for i in range(kinds.shape[0]):
        j = pack.act_var[i]
        if kinds[i] == KIND_FIXED:
            T = min(max(f[j], pack.T_min[i]), pack.T_max[i])
            thrust[i], angle[i] = T, pack.act_centre[i]
            out[j] = T
        elif kinds[i] == KIND_VECTORED:
            fx, fy = f[j], f[j + 1]
            mag = math.hypot(fx, fy)
            if mag <= 1e-12 * pack.T_max[i]:
                T = 0.0
                a = min(max(alpha_prev[i], pack.act_min[i]), pack.act_max[i])
            else:
                if lobe[i] == LOBE_REVERSE:
                    T, a = -mag, math.atan2(-fy, -fx)
                else:
                    T, a = mag, math.atan2(fy, fx)
                if not pack.act_full[i]:
                    c, h = pack.act_centre[i], pack.act_half[i]
                    d = math.remainder(a - c, 2.0 * math.pi)
                    a = c + min(max(d, -h), h)
                    a = min(max(a, pack.act_min[i]), pack.act_max[i])
                T = min(max(T, pack.T_min[i]), pack.T_max[i])
            thrust[i], angle[i] = T, a
            out[j], out[j + 1] = T * math.cos(a), T * math.sin(a)
        else:
            gain = Q * pack.fin_gain[i]
            d = 0.0 if gain <= 0.0 else f[j] / gain
            d = min(max(d, pack.act_min[i]), pack.act_max[i])
            delta[i - n_prop] = d
            out[j] = gain * d
    return out, thrust, angle, delta


def allocate(
    pack: AllocationPack,
    tau: npt.ArrayLike,
    *,
    Q: float = 0.0,
    alpha_prev: npt.ArrayLike | None = None,
    max_iter: int | None = None,
) -> Allocation:
    """Allocate ``tau`` to the actuators (plain NumPy reference; see the module docstring).

    Parameters
    ----------
    pack : AllocationPack
        From :func:`allocation_pack`.
    tau : array_like, shape (3,)
        Demanded ``[X, Y, N]`` in body axes, N, N, N m.
    Q : float
        Dynamic pressure of the air-relative speed at the fins, Pa (``rho V^2 / 2``; 0: the
        fins have no authority).
    alpha_prev : array_like, shape (n_propellers,), optional
        The propellers' present angles, rad: a vectored propeller asked for no thrust keeps
        its angle. Default the centre of each range.
    max_iter : int, optional
        Iteration limit of the active-set method; default ``4 (n_con + n) + 20``.

    Returns
    -------
    Allocation
    """
    tau_v = np.asarray(tau, dtype=np.float64).reshape(3)
    if not (math.isfinite(Q) and Q >= 0.0):
        raise ValueError(f"allocation: Q must be finite and >= 0 Pa, got {Q!r}")
    n = pack.B.shape[1]
    n_act = pack.act_kind.shape[0]
    n_prop = int(np.sum(pack.act_kind != KIND_FIN))
    prev = (
        pack.act_centre[:n_prop].copy()
        if alpha_prev is None
        else np.asarray(alpha_prev, dtype=np.float64).reshape(n_prop)
    )
    s = pack.cap_const + pack.cap_per_Q * Q
    A = pack.B * s[None, :] / pack.tau_scale[:, None]
    b = tau_v / pack.tau_scale
    w = pack.weight.copy()
    G = _constraint_matrix(pack)
    h = pack.con_h
    limit = 4 * (h.shape[0] + n) + 20 if max_iter is None else max_iter

    # 1. the weighted pseudo-inverse phi0 = W^-1 A^T (A W^-1 A^T)^-1 b
    M = (A / w[None, :]) @ A.T
    lam = _solve(M, b)
    phi0 = None if lam is None else (A.T @ lam) / w
    lobe = np.full(n_act, LOBE_FORWARD, dtype=np.int64)
    if phi0 is not None:
        for i in range(n_act):
            if pack.act_kind[i] == KIND_VECTORED and pack.act_rev[i]:
                j = pack.act_var[i]
                c = pack.act_centre[i]
                if phi0[j] * math.cos(c) + phi0[j + 1] * math.sin(c) < 0.0:
                    lobe[i] = LOBE_REVERSE
    on = _enabled(pack, lobe)
    status = SATURATED
    if phi0 is not None and np.all(G[on] @ phi0 <= h[on] + FEAS_TOL):
        phi = phi0
        status = EXACT
    else:
        # 2. WLS by a primal active set from phi = 0 (feasible: every set holds 0)
        H = pack.gamma * (A.T @ A) + np.diag(w)
        c_vec = -pack.gamma * (A.T @ b)
        phi = np.zeros(n)
        work: list[int] = []
        status = MAX_ITER
        for _ in range(limit):
            # the equality-constrained subproblem for the next iterate itself (not the
            # step, whose gradient H phi + c would lose digits to gamma):
            # [H G_W^T; G_W 0] [phi_new; lambda] = [-c; h_W]
            Gw = G[work]
            m = len(work)
            K = np.zeros((n + m, n + m))
            K[:n, :n] = H
            K[:n, n:] = Gw.T
            K[n:, :n] = Gw
            # the working set is independent by construction (a blocking constraint has
            # g p > 0 while G_W p = 0), so K is nonsingular; its scales mix gamma and 1,
            # so no pivot threshold is applied here
            try:
                x = np.linalg.solve(K, np.concatenate([-c_vec, h[work]]))
            except np.linalg.LinAlgError:  # numerically dependent: drop the newest
                work.pop()
                continue
            p = x[:n] - phi
            if np.max(np.abs(p)) <= STEP_TOL:
                if m == 0:
                    status = SATURATED
                    break
                mult = x[n:]
                k = int(np.argmin(mult))
                if mult[k] >= -STEP_TOL * (1.0 + float(np.max(np.abs(mult)))):
                    status = SATURATED
                    break
                work.pop(k)
                continue
            step, block = 1.0, -1
            for k in (int(i) for i in np.flatnonzero(on)):
                if k in work:
                    continue
                gp = G[k] @ p
                if gp > 1e-14:
                    room = (h[k] - G[k] @ phi) / gp
                    if room < step:
                        step, block = max(room, 0.0), k
            phi = phi + step * p
            if block >= 0:
                work.append(block)
        # 3. polish: the exact problem on the active set found
        m = len(work)
        Gw = G[work]
        K = np.zeros((n + 3 + m, n + 3 + m))
        K[:n, :n] = np.diag(w)
        K[:n, n : n + 3] = A.T
        K[:n, n + 3 :] = Gw.T
        K[n : n + 3, :n] = A
        K[n + 3 :, :n] = Gw
        polished = _solve(K, np.concatenate([np.zeros(n), b, h[work]]))
        if polished is not None:
            cand = polished[:n]
            if np.all(G[on] @ cand <= h[on] + FEAS_TOL) and np.max(
                np.abs(A @ cand - b)
            ) <= 1e-9 * max(1.0, float(np.max(np.abs(b)))):
                phi = cand
                status = EXACT
    f, thrust, angle, delta = _decode(pack, phi * s, lobe, Q, prev)
    delivered = pack.B @ f
    return Allocation(
        f=f,
        thrust=thrust,
        angle=angle,
        delta=delta,
        tau=delivered,
        residual=tau_v - delivered,
        saturated=status != EXACT,
        status=status,
    )


def allocate_rate_aware(
    pack: AllocationPack,
    apack: AllocationPack,
    tau: npt.ArrayLike,
    *,
    Q: float,
    angle: npt.ArrayLike,
    dt: float,
    dyn: DynamicsPack,
    x: FloatArray,
    y: FloatArray,
) -> tuple[Allocation, FloatArray]:
    """The engine's allocation at one sample (NumPy reference; "Rate-aware" in the module
    docstring).

    Parameters
    ----------
    pack : AllocationPack
        From :func:`allocation_pack`.
    apack : AllocationPack
        From :func:`angle_pack` (written: the angles of step 2).
    tau : array_like, shape (3,)
        Demanded ``[X, Y, N]``, N, N, N m.
    Q : float
        Dynamic pressure at the fins, Pa.
    angle : array_like, shape (n_propellers,)
        The propellers' present angles (states), rad.
    dt : float
        The sample, s.
    dyn : DynamicsPack
        The propellers' dynamics (:func:`stratoship.actuators.dynamics.dynamics_pack`).
    x, y : numpy.ndarray, shape (n_propellers,)
        The propellers' positions, m.

    Returns
    -------
    allocation : Allocation
        Step 2's: the thrust and fin commands, the delivered force, residual, saturation.
    angle_cmd : numpy.ndarray, shape (n_propellers,)
        The swivels' commands (step 1), rad.
    """
    a = np.asarray(angle, dtype=np.float64)
    static = allocate(pack, tau, Q=Q, alpha_prev=wrapped_angles(pack, a))
    cmd = swivel_commands(pack, a, static.angle, dyn.alpha_min, dyn.alpha_max)
    held = mean_angles(a, cmd, dt, dyn.tau_alpha, dyn.slew)
    set_angles(apack, x, y, held)
    return allocate(apack, tau, Q=Q, alpha_prev=held), cmd
