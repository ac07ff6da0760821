"""Control allocation: exact when it can be, minimal weighted residual within the limits
when it cannot (against scipy), the compiled lane kernel equal to the NumPy reference."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from scipy.optimize import lsq_linear, minimize

from stratoship.actuators import (
    ActuatorLayout,
    AllocationPack,
    Fin,
    FixedPropeller,
    VectoredPropeller,
    allocate,
    allocation_pack,
    allocation_workspace,
    haps20_layout,
    haps20_sizing,
)
from stratoship.actuators.allocation import (
    KIND_FIN,
    KIND_VECTORED,
    AllocationWorkspace,
    polygon_constraints,
)
from stratoship.actuators.kernels import _polish_futile, allocate_lane

FloatArray = npt.NDArray[np.float64]
#: ``allocate_lane`` without a warm start: every active set from phi = 0
NO_WARM = np.zeros((0, 1))


def _random_layout(
    rng: np.random.Generator, *, vectored: bool, fins: bool = True
) -> ActuatorLayout:
    while True:
        props: list[FixedPropeller | VectoredPropeller] = []
        for i in range(int(rng.integers(1 if vectored else 2, 5))):
            T_max = float(rng.uniform(200.0, 2000.0))
            T_min = -float(rng.uniform(0.0, T_max)) if rng.random() < 0.5 else 0.0
            x, y = float(rng.uniform(-60, 60)), float(rng.uniform(-25, 25))
            if vectored and rng.random() < 0.7:
                if rng.random() < 0.3:
                    lo, hi = -math.pi, math.pi
                else:
                    lo = float(rng.uniform(-math.pi, math.pi - 0.2))
                    hi = float(rng.uniform(lo + 0.1, math.pi))
                props.append(
                    VectoredPropeller(f"v{i}", x, y, T_max, T_min, angle_min=lo, angle_max=hi,
                                      weight=float(rng.uniform(0.5, 2.0)))
                )  # fmt: skip
            else:
                props.append(
                    FixedPropeller(f"p{i}", x, y, T_max, T_min, weight=float(rng.uniform(0.5, 2)),
                                   angle=float(rng.uniform(-math.pi, math.pi)))
                )  # fmt: skip
        fin = [Fin("rudder", float(rng.uniform(-60, -30)), 50.0, 2.5, 0.3)]
        try:
            return ActuatorLayout(tuple(props), tuple(fin) if fins and rng.random() < 0.5 else ())
        except ValueError:  # no yaw moment: draw again
            continue


def _random_tau(rng: np.random.Generator, pack: AllocationPack, scale: float) -> FloatArray:
    return rng.normal(size=3) * pack.tau_scale * scale


def _bounds(pack: AllocationPack, Q: float) -> tuple[FloatArray, FloatArray]:
    s = pack.cap_const + pack.cap_per_Q * Q
    fin = pack.act_kind[pack.var_owner] == KIND_FIN
    lb = np.where(fin, -s, pack.T_min[pack.var_owner])
    ub = np.where(fin, s, pack.T_max[pack.var_owner])
    return lb, ub


def _check_limits(pack: AllocationPack, layout: ActuatorLayout, a: object, Q: float) -> None:
    thrust = a.thrust  # type: ignore[attr-defined]
    angle = a.angle  # type: ignore[attr-defined]
    for i, p in enumerate(layout.propellers):
        assert p.T_min - 1e-9 <= thrust[i] <= p.T_max + 1e-9
        if isinstance(p, VectoredPropeller):
            assert p.angle_min - 1e-12 <= angle[i] <= p.angle_max + 1e-12
        else:
            assert angle[i] == p.angle
    for i, fin in enumerate(layout.fins):
        assert abs(a.delta[i]) <= fin.delta_max + 1e-12  # type: ignore[attr-defined]


def _weighted_sq(pack: AllocationPack, r: FloatArray) -> float:
    return float(np.sum((r / pack.tau_scale) ** 2))


def test_unsaturated_is_the_weighted_pseudo_inverse() -> None:
    rng = np.random.default_rng(11)
    exact = compared = 0
    for _ in range(200):
        layout = _random_layout(rng, vectored=bool(rng.random() < 0.5))
        pack = allocation_pack(layout)
        Q = float(rng.uniform(0.0, 30.0))
        tau = _random_tau(rng, pack, 0.05)
        a = allocate(pack, tau, Q=Q)
        _check_limits(pack, layout, a, Q)
        if a.saturated:
            continue
        exact += 1
        np.testing.assert_allclose(pack.B @ a.f, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
        np.testing.assert_allclose(a.tau, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
        # f = W^-1 B^T (B W^-1 B^T)^-1 tau with W = diag(weight / s^2), when it is feasible
        s = pack.cap_const + pack.cap_per_Q * Q
        Winv = np.where(s > 0.0, s**2 / pack.weight, 0.0)
        M = (pack.B * Winv) @ pack.B.T
        if np.linalg.cond(M) < 1e10:
            f_pi = Winv * (pack.B.T @ np.linalg.solve(M, tau))
            lb, ub = _bounds(pack, Q)
            box = pack.act_kind[pack.var_owner] != KIND_VECTORED
            feasible = np.all(f_pi[box] >= lb[box]) and np.all(f_pi[box] <= ub[box])
            # (a sector-limited propeller may need redistribution: compared on disks only)
            disks = all(pack.act_full[i] for i in range(len(pack.act_kind))
                        if pack.act_kind[i] == KIND_VECTORED)  # fmt: skip
            if (
                feasible
                and disks
                and all(
                    math.hypot(f_pi[j], f_pi[j + 1]) < 0.9 * pack.T_max[i]
                    for i, j in enumerate(pack.act_var)
                    if pack.act_kind[i] == KIND_VECTORED and pack.act_full[i]
                )
            ):
                np.testing.assert_allclose(a.f, f_pi, rtol=1e-8, atol=1e-8 * pack.tau_scale[0])
                compared += 1
    assert exact > 100
    assert compared > 20


def test_box_limited_residual_is_minimal_against_lsq_linear() -> None:
    """Fixed propellers and fins: the residual equals scipy's bounded least squares."""
    rng = np.random.default_rng(2019)
    saturated = 0
    for _ in range(300):
        layout = _random_layout(rng, vectored=False)
        pack = allocation_pack(layout)
        Q = float(rng.uniform(0.0, 30.0))
        tau = _random_tau(rng, pack, float(rng.uniform(0.1, 3.0)))
        a = allocate(pack, tau, Q=Q)
        lb, ub = _bounds(pack, Q)
        assert np.all(a.f >= lb - 1e-9)
        assert np.all(a.f <= ub + 1e-9)
        _check_limits(pack, layout, a, Q)
        A = pack.B / pack.tau_scale[:, None]
        b = tau / pack.tau_scale
        ref = lsq_linear(A, b, bounds=(lb, ub + 1e-300), method="bvls", tol=1e-14)
        r_ref = float(np.sum((A @ ref.x - b) ** 2))
        r_me = _weighted_sq(pack, a.residual)
        scale = float(np.sum(b**2))
        assert r_me <= r_ref + 1e-8 * scale
        assert a.saturated == (r_ref > 1e-8 * scale) or r_me <= 1e-8 * scale
        saturated += a.saturated
        np.testing.assert_allclose(a.residual, tau - pack.B @ a.f, atol=1e-9 * pack.tau_scale[2])
    assert saturated > 100


def test_vectored_limits_and_residual_against_slsqp() -> None:
    """Vectored propellers: every limit held, the residual no worse than SLSQP's on the
    same polygons (the allocator's convex model of each propeller)."""
    rng = np.random.default_rng(7)
    for _ in range(60):
        layout = _random_layout(rng, vectored=True)
        pack = allocation_pack(layout)
        Q = float(rng.uniform(0.0, 30.0))
        tau = _random_tau(rng, pack, float(rng.uniform(0.3, 3.0)))
        a = allocate(pack, tau, Q=Q)
        _check_limits(pack, layout, a, Q)
        for i, p in enumerate(layout.propellers):
            if isinstance(p, VectoredPropeller):
                j = int(pack.act_var[i])
                assert math.hypot(a.f[j], a.f[j + 1]) <= p.T_max * (1 + 1e-12)
        # the same lobes as the allocator chose (from the signs of its thrust)
        lobes = np.ones(pack.act_kind.shape[0], dtype=np.int64)
        lobes[: layout.n_propellers] = np.where(a.thrust < 0.0, 2, 1)
        G, h = polygon_constraints(pack, Q, lobes)
        A = pack.B / pack.tau_scale[:, None]
        b = tau / pack.tau_scale
        r_ref = _slsqp_residual(A, b, G, h, float(pack.tau_scale[0]))
        assert _weighted_sq(pack, a.residual) <= r_ref + 1e-7 * float(np.sum(b**2))


def _slsqp_residual(A: FloatArray, b: FloatArray, G: FloatArray, h: FloatArray,
                    T_ref: float) -> float:  # fmt: skip
    """min ||A f - b||^2 s.t. G f <= h by SLSQP (f in units of T_ref)."""
    ref = minimize(
        lambda f: float(np.sum((A @ (f * T_ref) - b) ** 2)),
        np.zeros(A.shape[1]),
        jac=lambda f: 2.0 * T_ref * A.T @ (A @ (f * T_ref) - b),
        constraints=[{"type": "ineq", "fun": lambda f: h - G @ (f * T_ref),
                      "jac": lambda f: -G * T_ref}],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )  # fmt: skip
    return float(np.sum((A @ (ref.x * T_ref) - b) ** 2))


def _lane(
    pack: AllocationPack,
    layout: ActuatorLayout,
    tau: FloatArray,
    Q: float,
    prev: FloatArray,
    ws: AllocationWorkspace | None = None,
) -> tuple[int, FloatArray, FloatArray, FloatArray, FloatArray]:
    ws = allocation_workspace(pack) if ws is None else ws
    f = np.zeros(pack.B.shape[1])
    T = np.zeros(layout.n_propellers)
    ang = np.zeros(layout.n_propellers)
    delta = np.zeros(layout.n_fins)
    out = np.zeros(3)
    status = allocate_lane(pack, ws, Q, tau[0], tau[1], tau[2], prev, f, T, ang, delta, out,
                           False, NO_WARM, 0)  # fmt: skip
    return int(status), f, T, ang, out


def test_a_kept_elimination_gives_the_same_bits() -> None:
    # a layout without fins: with ``fixed`` the workspace keeps A and the pseudo-inverse's
    # elimination from the first call, and every workspace its enabled mask where no
    # constraint has a lobe; every later call must equal a fresh one to the bit
    rng = np.random.default_rng(8)
    for _ in range(20):
        layout = _random_layout(rng, vectored=bool(rng.random() < 0.7), fins=False)
        pack = allocation_pack(layout)
        kept = allocation_workspace(pack)
        n_prop = layout.n_propellers
        for _ in range(10):
            tau = _random_tau(rng, pack, float(rng.uniform(0.05, 3.0)))
            prev = rng.uniform(-1.0, 1.0, n_prop)
            outs = []
            for ws, fixed in ((kept, True), (allocation_workspace(pack), False)):
                arrays = (np.zeros(pack.B.shape[1]), np.zeros(n_prop), np.zeros(n_prop),
                          np.zeros(0), np.zeros(3))  # fmt: skip
                status = allocate_lane(pack, ws, 0.0, tau[0], tau[1], tau[2], prev, *arrays,
                                       fixed, NO_WARM, 0)  # fmt: skip
                outs.append((status, *arrays))
            assert kept.ready[0] == 1
            # the enabled mask: kept for good without lobes, chosen per call with them
            lobed = bool(np.any(pack.con_lobe != 0))
            assert kept.ready[2] == (2 if lobed else 1)
            assert outs[0][0] == outs[1][0]
            for a, b in zip(outs[0][1:], outs[1][1:], strict=True):
                assert np.array_equal(a, b)


def test_numba_equals_numpy() -> None:
    rng = np.random.default_rng(5)
    for _ in range(150):
        layout = _random_layout(rng, vectored=bool(rng.random() < 0.7))
        pack = allocation_pack(layout)
        Q = float(rng.uniform(0.0, 30.0))
        tau = _random_tau(rng, pack, float(rng.uniform(0.05, 3.0)))
        prev = rng.uniform(-1.0, 1.0, layout.n_propellers)
        a = allocate(pack, tau, Q=Q, alpha_prev=prev)
        status, f, T, _ang, out = _lane(pack, layout, tau, Q, prev)
        assert status == a.status
        tol = 1e-12 if status == 0 else 1e-7
        np.testing.assert_allclose(f, a.f, rtol=0, atol=tol * pack.tau_scale[0])
        np.testing.assert_allclose(T, a.thrust, rtol=0, atol=tol * pack.tau_scale[0])
        np.testing.assert_allclose(out, a.tau, rtol=0, atol=tol * pack.tau_scale[2])


def _con_rows(pack: AllocationPack, v: FloatArray) -> FloatArray:
    """``G v`` for every constraint of the pack."""
    return pack.con_g1 * v[pack.con_j1] + pack.con_g2 * v[pack.con_j2]


def test_a_warm_start_reaches_the_cold_optimum() -> None:
    # each lane's active set starts from its last optimum and working set (allocate_lane's
    # ``warm``); over slowly wandering demands, as a law's, every call must give the cold
    # start's status and forces to the numba-vs-NumPy tolerance, the kept set must be
    # active at the kept point, and the warm start must have been taken
    rng = np.random.default_rng(21)
    started = saturated = 0
    for _ in range(40):
        layout = _random_layout(rng, vectored=bool(rng.random() < 0.8))
        pack = allocation_pack(layout)
        n = pack.B.shape[1]
        warm = np.zeros((1 + 2 * n, 3))
        warm[0] = -1.0
        lane = 1
        ws_warm = allocation_workspace(pack)
        Q = float(rng.uniform(0.0, 30.0))
        tau = _random_tau(rng, pack, 2.0)
        prev = rng.uniform(-1.0, 1.0, layout.n_propellers)
        for _ in range(25):
            tau = tau + _random_tau(rng, pack, 0.15)
            before = int(warm[0, lane])
            arrays = (np.zeros(n), np.zeros(layout.n_propellers), np.zeros(layout.n_propellers),
                      np.zeros(layout.n_fins), np.zeros(3))  # fmt: skip
            status = allocate_lane(pack, ws_warm, Q, tau[0], tau[1], tau[2], prev, *arrays,
                                   False, warm, lane)  # fmt: skip
            cold = _lane(pack, layout, tau, Q, prev)
            assert status == cold[0]
            tol = 1e-7 * pack.tau_scale[0]
            np.testing.assert_allclose(arrays[0], cold[1], rtol=0, atol=tol)
            np.testing.assert_allclose(arrays[4], cold[4], rtol=0, atol=1e-7 * pack.tau_scale[2])
            untouched = np.r_[-1.0, np.zeros(2 * n)]  # the other lanes' starts, as set
            assert np.array_equal(warm[:, 0], untouched)
            assert np.array_equal(warm[:, 2], untouched)
            if np.any(ws_warm.in_set):  # the active set ran: its result was kept
                saturated += 1
                m = int(warm[0, lane])
                assert m == int(np.sum(ws_warm.in_set))
                work = warm[1 + n : 1 + n + m, lane].astype(np.int64)
                assert np.all(ws_warm.in_set[work] == 1)
                phi = warm[1 : 1 + n, lane]
                # active at the kept point, to the start's tolerance (kernels._WARM_TOL)
                np.testing.assert_allclose(_con_rows(pack, phi)[work], pack.con_h[work],
                                           rtol=0, atol=1e-8)  # fmt: skip
                started += before >= 0
    assert saturated > 200, saturated
    assert started > 150, started


def test_a_warm_start_outside_the_limits_is_not_taken() -> None:
    # a kept point outside an enabled limit (a stale or corrupted start) must be refused:
    # the call is the cold one, to the bit
    rng = np.random.default_rng(22)
    ran = 0
    for _ in range(30):
        layout = _random_layout(rng, vectored=True, fins=False)
        pack = allocation_pack(layout)
        n = pack.B.shape[1]
        tau = _random_tau(rng, pack, 3.0)
        prev = np.zeros(layout.n_propellers)
        cold = _lane(pack, layout, tau, 0.0, prev)
        far = 10.0 + 10.0 * rng.random(n)  # outside every polygon of normalised radius 1
        warm = np.zeros((1 + 2 * n, 1))
        warm[1 : 1 + n, 0] = far
        ws = allocation_workspace(pack)
        arrays = (np.zeros(n), np.zeros(layout.n_propellers), np.zeros(layout.n_propellers),
                  np.zeros(0), np.zeros(3))  # fmt: skip
        status = allocate_lane(pack, ws, 0.0, tau[0], tau[1], tau[2], prev, *arrays, False,
                               warm, 0)  # fmt: skip
        assert status == cold[0]
        assert np.array_equal(arrays[0], cold[1])
        ran += not np.array_equal(warm[1 : 1 + n, 0], far)  # the active set ran and kept
    assert ran > 10, ran


def test_a_polish_skipped_as_futile_would_have_failed() -> None:
    # the kernel skips the polish where the WLS optimum's residual proves it would fail;
    # wherever it did, the reference (which always polishes) must also end saturated, and
    # over these demands both outcomes of the polish must occur
    rng = np.random.default_rng(11)
    futile = met = 0
    for _ in range(400):
        layout = _random_layout(rng, vectored=bool(rng.random() < 0.7))
        pack = allocation_pack(layout)
        Q = float(rng.uniform(0.0, 30.0))
        tau = _random_tau(rng, pack, float(rng.uniform(0.2, 4.0)))
        prev = rng.uniform(-1.0, 1.0, layout.n_propellers)
        ws = allocation_workspace(pack)
        status = _lane(pack, layout, tau, Q, prev, ws)[0]
        a = allocate(pack, tau, Q=Q, alpha_prev=prev)
        assert status == a.status
        if status == 1:
            b = np.asarray(tau) / pack.tau_scale
            skipped = _polish_futile(pack, ws.A, ws.w, ws.phi, b[0], b[1], b[2], pack.gamma)
            futile += bool(skipped)
        # met after redistribution: the active set ran (a fresh workspace's in_set is set
        # only there) and the polish succeeded
        met += status == 0 and bool(np.any(ws.in_set))
    assert futile > 50, futile
    assert met > 10, met


def test_fin_has_no_authority_without_airspeed() -> None:
    layout = ActuatorLayout(fins=(Fin("rudder", -50.0, 60.0, 2.5, 0.35),))
    pack = allocation_pack(layout)
    still = allocate(pack, [0.0, 100.0, -5000.0], Q=0.0)
    assert still.saturated
    assert still.delta[0] == 0.0
    assert np.all(still.f == 0.0)
    moving = allocate(pack, [0.0, 100.0, -5000.0], Q=20.0)
    assert abs(moving.delta[0]) > 0.0
    assert abs(moving.delta[0]) <= 0.35
    with pytest.raises(ValueError, match="Q must be finite and >= 0"):
        allocate(pack, [0.0, 0.0, 0.0], Q=-1.0)


def test_zero_thrust_keeps_the_angle() -> None:
    layout = haps20_layout()
    pack = allocation_pack(layout)
    a = allocate(pack, [0.0, 0.0, 0.0], alpha_prev=[0.3, -0.2, 4.0])
    np.testing.assert_array_equal(a.thrust, 0.0)
    np.testing.assert_allclose(a.angle, [0.3, -0.2, math.pi / 2])  # clipped to the stop


def test_haps20_holds_25_m_s() -> None:
    z = haps20_sizing()
    pack = allocation_pack(haps20_layout())
    a = allocate(pack, [z["drag_top"], 0.0, 0.0])
    assert not a.saturated
    np.testing.assert_allclose(a.thrust.sum(), z["drag_top"], rtol=1e-9)
    # the margin: 3 kN forward, and a pure yaw moment of 2 x 1 kN x (b + ...) + stern
    full = allocate(pack, [3000.0, 0.0, 0.0])
    assert not full.saturated
    over = allocate(pack, [3500.0, 0.0, 0.0])
    assert over.saturated
    assert over.residual[0] == pytest.approx(500.0, rel=1e-6)
