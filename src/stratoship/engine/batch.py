"""Running a batch through a law's compiled kernel: one run, thousands, or in pieces.

:func:`run_batch` simulates N runs (one airship each: its own parameters, initial state
and target) under one control law; :class:`Batch` is the same batch held open, advanced
``k`` samples at a time and continued with the bits of one uninterrupted run (for an
environment that steps the airships, or a checkpointed long run: a :class:`Batch` pickles).

The runs go in groups of :data:`LANES` simulated in lockstep by one thread, the groups
spread over the cores by a pool of threads (the compiled core releases the GIL, so one
compiled core serves a run alone, a batch on one thread and a batch on all of them);
leftover runs run alone (a padded group would cost a whole group's time per thread),
except in the lean core (no wind, no actuators: every lane vectorises), where they fill one
more group, padded with copies of a run, so that the batch needs one lane count's code. A
run's bits are the same in any group, alone or in any batch, on any thread.
"""

from __future__ import annotations

import concurrent.futures
import functools
import itertools
import math
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from stratoship.actuators.allocation import (
    AllocationPack,
    allocation_pack,
    allocation_workspace,
    angle_pack,
)
from stratoship.actuators.dynamics import DynamicsPack, dynamics_pack
from stratoship.actuators.layout import ActuatorLayout
from stratoship.bounds import require_batch_memory
from stratoship.control.base import ControlLaw, LawContext, LawPack
from stratoship.disturbances import Disturbance
from stratoship.engine.actuator_lanes import N_AF, N_AS, ax_rows
from stratoship.engine.codegen import (
    bound_law_functions,
    compile_elsewhere,
    core_function,
    core_is_compiled,
    function_types,
    is_compiled,
    law_is_compiled,
)
from stratoship.engine.config import (
    ACTUATOR_METRICS,
    CHANNELS,
    METRIC_NAMES,
    Actuation,
    ActuatorScratch,
    BatchArrays,
    Grid,
    Limits,
    Model,
    SavePolicy,
    Signals,
    Tolerances,
    Trajectories,
    actuator_channels,
)
from stratoship.engine.layout import N_CORE, X
from stratoship.guidance import VANE_MIN_WIND, FixedTarget, Reference, vane_gain
from stratoship.model.aero import AERO_DEFAULT, AeroModel
from stratoship.params import PARAM_NAMES, AirshipParams
from stratoship.wind import Wind, run_keys

__all__ = ["LANES", "Batch", "run_batch", "start_batch"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Runs simulated in lockstep by one thread (measured: 16 lanes vectorise, 32 and 64 gain
#: 3-10 % per run-step but leave more runs alone at campaign sizes; docs/campaigns.md).
LANES: Final = 16


#: Runs alone advanced by at least this many samples are spread over the threads.
_SPREAD_ALONE: Final = 1000

#: A batch with no wind, no actuators and the default aerodynamics runs in the lean core
#: (the same code less the rest, which compiles in about half the time:
#: :func:`stratoship.engine.codegen.core_text`);
#: False sends every batch to the full core (a test compares the two).
LEAN_CORE = True


def _threads() -> int:
    """Threads a batch's lane groups spread over: numba's thread count (default: the cores;
    ``NUMBA_NUM_THREADS`` sets it)."""
    from numba.core import config

    return max(1, int(config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


@functools.lru_cache(maxsize=1)
def _pool() -> concurrent.futures.ThreadPoolExecutor:
    """The threads that run lane groups; the compiled core releases the GIL."""
    return concurrent.futures.ThreadPoolExecutor(
        max_workers=_threads(), thread_name_prefix="stratoship"
    )


def _disturbance_table(
    disturbance: Disturbance, dt: float, n_steps: int, substeps: int
) -> FloatArray:
    """tau_d at every RK4 stage time of the horizon, shape (2 n_steps substeps + 1, 3).

    Row ``2 g`` is the start of RK4 step ``g = k substeps + sub``, row ``2 g + 1`` its
    midpoint and row ``2 g + 2`` its end (the next step's start); the times are formed as
    the kernel forms them (``k dt + sub h``, ``+ h / 2``, ``+ h``). The disturbance is the
    same for every run of a batch, so it is evaluated once per batch (vectorised), not once
    per run and stage; and a table of at most :data:`_KEPT_TABLE_ROWS` rows is kept for the
    next batch of the same disturbance and horizon (a tuning study, a Gymnasium environment
    or a benchmark runs the same scenario again). The kernel only reads it.
    """
    if 2 * n_steps * substeps + 1 <= _KEPT_TABLE_ROWS:
        return _kept_disturbance_table(disturbance, dt, n_steps, substeps)
    return _new_disturbance_table(disturbance, dt, n_steps, substeps)


#: The longest disturbance table kept between batches (2.4 MB; a 24 h run at dt 0.1 s has
#: 1,728,001 rows and is built each time).
_KEPT_TABLE_ROWS: Final = 100_001


def _new_disturbance_table(
    disturbance: Disturbance, dt: float, n_steps: int, substeps: int
) -> FloatArray:
    return np.ascontiguousarray(disturbance.force(_stage_times(dt, n_steps, substeps)))


#: The last few short tables (keyed by the frozen, hashable disturbance and the horizon).
_kept_disturbance_table = functools.lru_cache(maxsize=8)(_new_disturbance_table)


def _stage_times(dt: float, n_steps: int, substeps: int) -> FloatArray:
    """The RK4 stage times of the horizon (see :func:`_disturbance_table`)."""
    h = dt / substeps
    ts = (np.arange(n_steps, dtype=np.float64)[:, None] * dt
          + np.arange(substeps, dtype=np.float64)[None, :] * h).ravel()  # fmt: skip
    times = np.empty(2 * n_steps * substeps + 1)
    times[0] = 0.0
    times[1::2] = ts + 0.5 * h
    times[2::2] = ts + h
    return times


def _signals(
    wind: Wind | tuple[float, float],
    disturbance: Disturbance,
    tracking: bool,
    ref_tab: FloatArray,
    dt: float,
    n_steps: int,
    substeps: int,
    seed: int,
    runs: npt.ArrayLike,
    n_runs: int,
    *,
    station: bool = False,
    vane: float = 0.0,
) -> Signals:
    """The kernel's time tables and wind inputs (:data:`stratoship.engine.config.Signals`);
    ``vane`` the weathervane's filter gain (:func:`stratoship.guidance.vane_gain`)."""
    if not isinstance(wind, Wind):
        values = tuple(wind)
        if len(values) != 2:
            raise ValueError(f"wind.velocity must be 2 values, got {list(values)!r}")
        wind = Wind.constant(values)
    wind.check_horizon(n_steps * dt)
    run_index = np.asarray(runs, dtype=np.int64).reshape(-1)
    if run_index.shape[0] != n_runs:
        raise ValueError(f"runs must give {n_runs} run indices, got {run_index.shape[0]}")
    if wind.is_constant:
        wind_tab = np.ascontiguousarray(wind.table(np.zeros(1)))
    else:
        wind_tab = np.ascontiguousarray(wind.table(_stage_times(dt, n_steps, substeps)))
    turb = wind.turbulence if wind.has_turbulence else None
    if turb is not None:
        turb_par = np.array([turb.sigma, turb.scale_length, turb.min_airspeed, 0.0])
        turb_every = turb.every(dt)
        keys = run_keys(seed, run_index)
    else:
        turb_par = np.zeros(4)
        turb_every = 1
        keys = np.zeros(n_runs, dtype=np.uint64)
    if wind.field is not None:
        fields, field_grid = wind.field.draw(seed, run_index)
    else:
        fields, field_grid = np.zeros((1, 2, 2, 2, 2)), np.array([0.0, 1, 2, 0, 1, 2, 0, 1, 2])
    return Signals(
        _disturbance_table(disturbance, dt, n_steps, substeps), tracking, ref_tab,
        not wind.is_zero, wind_tab, not wind.is_constant, turb is not None, turb_par,
        int(turb_every), keys, wind.field is not None, np.ascontiguousarray(fields),
        np.ascontiguousarray(field_grid, dtype=np.float64), station, float(vane),
        float(VANE_MIN_WIND),
    )  # fmt: skip


def _empty_pack() -> AllocationPack:
    """An :class:`AllocationPack` of no actuator, of the numba type of a real one (the core
    takes the same types with and without actuators, so it compiles once)."""
    f0 = np.zeros(0)
    i0 = np.zeros(0, dtype=np.int64)
    return AllocationPack(
        B=np.zeros((3, 0)), cap_const=f0, cap_per_Q=f0, weight=f0, var_owner=i0,
        act_kind=i0, act_var=i0, act_centre=f0, act_half=f0, act_min=f0, act_max=f0,
        act_full=i0, act_rev=i0, T_min=f0, T_max=f0, fin_gain=f0, con_j1=i0, con_j2=i0,
        con_g1=f0, con_g2=f0, con_h=f0, con_lobe=i0, con_owner=i0, tau_scale=np.ones(3),
        gamma=1.0,
    )  # fmt: skip


def _actuation(layout: ActuatorLayout | None) -> Actuation:
    """The kernel's :data:`stratoship.engine.config.Actuation` for a layout (or none)."""
    if layout is None:
        f0 = np.zeros(0)
        return Actuation(False, _empty_pack(), DynamicsPack(*([f0] * 8)), np.zeros((4, 0)),
                         np.zeros((2, 0)))  # fmt: skip
    if not isinstance(layout, ActuatorLayout):
        raise TypeError(f"actuators must be an ActuatorLayout, got {type(layout).__name__}")
    pack = allocation_pack(layout)  # C arrays, the types of _empty_pack()'s
    props = layout.propellers
    if props:
        dyn = DynamicsPack(*(np.ascontiguousarray(v, dtype=np.float64)
                             for v in dynamics_pack(layout)))  # fmt: skip
    else:
        dyn = DynamicsPack(*([np.zeros(0)] * 8))
    prop = np.array([[p.x for p in props], [p.y for p in props],
                     [p.disk_area for p in props], [p.efficiency for p in props]],
                    dtype=np.float64).reshape(4, len(props))  # fmt: skip
    fin = np.array([[f.x for f in layout.fins], [f.area * f.C_L_delta for f in layout.fins]],
                   dtype=np.float64).reshape(2, len(layout.fins))  # fmt: skip
    return Actuation(True, pack, dyn, np.ascontiguousarray(prop), np.ascontiguousarray(fin))


def _scratch(act: Actuation, apack: AllocationPack) -> ActuatorScratch:
    """One thread's allocation workspace and output arrays (``apack``: the layout's
    :func:`~stratoship.actuators.allocation.angle_pack`, copied where the calls write)."""
    n = act.pack.B.shape[1]
    n_prop = act.prop.shape[1]
    own = apack._replace(B=apack.B.copy(), act_centre=apack.act_centre.copy())
    return ActuatorScratch(
        allocation_workspace(act.pack), np.zeros(n), np.zeros(n_prop), np.zeros(n_prop),
        np.zeros(act.fin.shape[1]), np.zeros(3), np.zeros(n_prop), own,
        allocation_workspace(own), np.zeros(own.B.shape[1]),
    )  # fmt: skip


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


@dataclass
class _Part:
    """The groups of one lane count and their state (work arrays, law state, flags)."""

    lanes: tuple[int, ...]
    groups: IntArray
    W: FloatArray
    S: tuple[FloatArray, ...]
    G: IntArray
    AS: FloatArray
    AF: FloatArray
    AX: FloatArray


class Batch:
    """A batch of runs held open: advanced in pieces, continued bit for bit.

    Build one with :func:`start_batch`; :func:`run_batch` is ``start_batch(...)`` then
    :meth:`advance` to the end and :meth:`result`.

    Attributes
    ----------
    k : int
        Controller samples simulated so far (the runs stand at ``t = k dt``).
    n_steps : int
        Samples of the horizon; the batch is done when ``k == n_steps``.
    """

    def __init__(
        self,
        *,
        law: ControlLaw,
        pack: LawPack,
        x0: FloatArray,
        eta_d: FloatArray,
        plant: FloatArray,
        model: Model,
        signals: Signals,
        grid: Grid,
        slots: IntArray,
        n_kept: int,
        parallel: bool,
        actuators: ActuatorLayout | None = None,
    ) -> None:
        self.law = law
        self.pack = pack
        self.V, self.T, self._rows = pack.arrays()
        self.mapping = int(law.mapping_code())
        self.updates = bool(type(law).updates)
        self.x0 = x0
        self.eta_d = eta_d
        self.plant = plant
        self.model = model
        self.signals = signals
        self.grid = grid
        self.slots = slots
        self.parallel = parallel
        n_runs = x0.shape[0]
        every = grid.every
        n_rows = grid.n_steps // every + 1 if every > 0 else 0
        self.actuators = actuators
        self.act = _actuation(actuators)
        self.apack = angle_pack(self.act.pack) if self.act.on else self.act.pack
        self.lean = (
            LEAN_CORE
            and not (signals.wind_on or signals.turb_on or signals.field_on or self.act.on)
            and model.aero_kind == AERO_DEFAULT
        )
        self.channels = CHANNELS
        if actuators is not None:
            names = tuple(p.name for p in actuators.propellers)
            fins = tuple(f.name for f in actuators.fins)
            self.channels = CHANNELS + actuator_channels(names, fins)
        self.traj = np.empty((n_kept, n_rows, len(self.channels)))
        self.met = np.empty((n_runs, len(METRIC_NAMES)))
        self.act_met = np.full((n_runs if self.act.on else 0, len(ACTUATOR_METRICS)), np.nan)
        self.status = np.empty(n_runs, dtype=np.int8)
        self.steps = np.empty(n_runs, dtype=np.int64)
        self.k = 0
        self.n_steps = int(grid.n_steps)
        self._width = N_CORE + sum(size for _, size in type(law).blocks)
        n_full = n_runs // LANES
        runs = np.arange(n_runs, dtype=np.int64)
        groups = runs[: n_full * LANES].reshape(n_full, LANES)
        left = runs[n_full * LANES :]
        self._parts: list[_Part] = []
        if n_full > 0 and left.size > 0 and self.lean:
            # the leftover runs fill one more lane group, padded with copies of the last
            # run: a lane's bits are those of the run alone, so a copy writes the same
            # numbers to the same rows, and the batch needs the one lane count's code only
            pad = np.concatenate([left, np.full(LANES - left.size, left[-1], dtype=np.int64)])
            groups = np.vstack([groups, pad[None, :]])
            left = left[:0]
        if groups.shape[0] > 0:
            self._parts.append(self._part(groups))
        if left.size > 0:
            self._parts.append(self._part(left.reshape(-1, 1)))

    def _part(self, groups: IntArray) -> _Part:
        n_groups, L = groups.shape
        if self.act.on:  # the actuators' state (placeholders of the same type without)
            n_prop = max(1, self.act.prop.shape[1])
            n_fin = max(1, self.act.fin.shape[1])
            n_ax = ax_rows(self.act.pack.B.shape[1], self.apack.B.shape[1])
            shapes = ((N_AS, n_prop, L), (N_AF, n_fin, L), (n_ax, L))
        else:
            shapes = ((1, 1, 1), (1, 1, 1), (1, 1))
        return _Part(
            lanes=(0,) * L,
            groups=np.ascontiguousarray(groups),
            W=np.zeros((n_groups, self._width * L)),
            S=tuple(np.zeros((n_groups, rows, L)) for rows in self._rows),
            G=np.zeros((n_groups, L + 3), dtype=np.int64),
            AS=np.zeros((n_groups, *shapes[0])),
            AF=np.zeros((n_groups, *shapes[1])),
            AX=np.zeros((n_groups, *shapes[2])),
        )

    @property
    def done(self) -> bool:
        """True once the last sample is simulated and every run's results are written."""
        return self.k >= self.n_steps

    def advance(self, samples: int | None = None) -> Batch:
        """Simulate the next ``samples`` controller samples (default: to the end).

        Parameters
        ----------
        samples : int, optional
            How many samples to simulate (>= 1); fewer if the horizon ends first.

        Returns
        -------
        Batch
            This batch (so calls chain).
        """
        if samples is None:
            samples = self.n_steps - self.k
        if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 0:
            raise ValueError(f"samples must be an integer >= 0, got {samples!r}")
        if self.done or samples == 0:
            return self
        k0 = self.k
        k1 = min(self.n_steps, k0 + int(samples))
        helpers, law_helper = self._compile_in_parallel()
        for i, part in enumerate(self._parts):
            L = len(part.lanes)
            helper = helpers.get(i)
            if helper is not None:
                helper.wait()  # it has put this part's code in the cache
            if i == 0 and law_helper is not None:
                # the core compiles here, typed by the law functions' types, while the
                # other process compiles the law's functions
                typed = self._core_args(part, 0, 1, k0, k1, tuple(function_types(L).values()))
                core_function("run_groups_serial", L, typed, lean=self.lean)
                law_helper.wait()
            law = bound_law_functions(self.law, L)
            calls = [self._core_args(part, a, b, k0, k1, law)
                     for a, b in self._slices(part, k1 - k0)]  # fmt: skip
            run = core_function("run_groups_serial", L, calls[0], lean=self.lean)  # once
            if len(calls) == 1:
                run(*calls[0])
            else:  # groups a..b-1 on each thread, without the GIL
                for task in [_pool().submit(run, *args) for args in calls]:
                    task.result()
        self.k = k1
        return self

    def _core_args(
        self, part: _Part, a: int, b: int, k0: int, k1: int, law: tuple[Any, ...]
    ) -> tuple[Any, ...]:
        """The arguments of :func:`~stratoship.engine.kernel.run_groups_serial` for the
        part's groups ``a .. b - 1`` over samples ``k0 .. k1`` (``law``: its four functions,
        or their numba types to compile the core by)."""
        return (
            part.lanes, part.groups[a:b], k0, k1, self.x0, self.eta_d, self.plant,
            self.model, self.signals, self.grid, self.mapping, self.updates, *law,
            self.V, self.T,
            part.W[a:b], tuple(s[a:b] for s in part.S), part.G[a:b], self.slots,
            self.traj, self.met, self.status, self.steps, self.act,
            _scratch(self.act, self.apack), part.AS[a:b], part.AF[a:b], part.AX[a:b],
            self.act_met,
        )  # fmt: skip

    def _slices(self, part: _Part, samples: int) -> list[tuple[int, int]]:
        """The part's groups cut into slices for the threads: one slice for a serial batch
        or a single group; else about four slices per thread (a slice's cost varies: runs
        that fail end early). The runs alone are spread too when they advance at least
        :data:`_SPREAD_ALONE` samples (a station campaign of a few 24 h runs is nothing but
        runs alone, and ran on one core); a few samples at a time (an environment's step)
        stay on this thread, where a thread's hand-over would cost more than the work."""
        n = part.groups.shape[0]
        threads = _threads()
        alone_and_short = len(part.lanes) == 1 and samples < _SPREAD_ALONE
        if not self.parallel or alone_and_short or n == 1 or threads == 1:
            return [(0, n)]
        k = min(n, 4 * threads)
        bounds = np.linspace(0, n, k + 1).round().astype(int)
        return [(int(a), int(b)) for a, b in itertools.pairwise(bounds) if b > a]

    def _compile_in_parallel(
        self,
    ) -> tuple[dict[int, subprocess.Popen[bytes]], subprocess.Popen[bytes] | None]:
        """Other processes compile what this one would compile after its first piece, at
        the same time (a first use costs the longest compile, not their sum).

        When more than one part's code is not compiled yet, the later ones (the law's
        functions and the core for their lane count) compile in other processes while this
        one compiles the first. When only the first part's is missing, the law's functions
        compile in another process while this one compiles the core (a batch in the lean
        core has one part). Returns the helpers by part, and the law's helper (or None).
        """
        lanes = [len(part.lanes) for part in self._parts]
        missing = [
            i for i, L in enumerate(lanes)
            if not is_compiled(self.law, "run_groups_serial", L, lean=self.lean)
        ]  # fmt: skip
        helpers = {}
        for i in missing[1:]:
            helper = compile_elsewhere(self.law, "run_groups_serial", lanes[i], lean=self.lean)
            if helper is not None:
                helpers[i] = helper
        law_helper = None
        if (
            missing == [0]
            and not law_is_compiled(self.law, lanes[0])
            and not core_is_compiled("run_groups_serial", lanes[0], lean=self.lean)
        ):
            law_helper = compile_elsewhere(self.law, None, lanes[0])
        return helpers, law_helper

    def state(self) -> FloatArray:
        """Each run's state now, shape (n_runs, 6): ``[x, y, psi, u, v, r]``.

        Before the first :meth:`advance`, the initial states; a run that has stopped
        (diverged or non-finite; its results are written) reads as NaN.
        """
        if self.k == 0:
            return self.x0.copy()
        out = np.empty((self.x0.shape[0], 6))
        for part in self._parts:
            L = len(part.lanes)
            for g in range(part.groups.shape[0]):
                W = part.W[g]
                for n in range(L):
                    run = part.groups[g, n]
                    if part.G[g, n] == 0 and not self.done:
                        out[run] = np.nan
                        continue
                    for j in range(6):
                        out[run, j] = W[(X + j) * L + n]
        return out

    def states(
        self, out: FloatArray | None = None, ok: npt.NDArray[np.bool_] | None = None
    ) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        """Each run's state as the engine holds it, and whether it still runs (compiled).

        Unlike :meth:`state`, a stopped run is not masked, and the heading's cos and sin
        come as the engine carries them (what :meth:`stratoship.Stepper.command` takes as
        ``heading`` to give the engine's force bit for bit).

        Parameters
        ----------
        out : numpy.ndarray, shape (n_runs, 8), optional
            Written in place: ``[x, y, psi, u, v, r, cos psi, sin psi]`` per run.
        ok : numpy.ndarray of bool, shape (n_runs,), optional
            Written in place: false for a run that has failed (diverged or non-finite; its
            lane idles parked on its target, its status and metrics are written).

        Returns
        -------
        tuple of numpy.ndarray
            ``(out, ok)``.
        """
        n_runs = self.x0.shape[0]
        out = np.empty((n_runs, 8)) if out is None else out
        ok = np.empty(n_runs, dtype=np.bool_) if ok is None else ok
        if out.shape != (n_runs, 8) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C float64 array of shape ({n_runs}, 8)")
        if ok.shape != (n_runs,) or ok.dtype != np.bool_:
            raise ValueError(f"ok must be a bool array of shape ({n_runs},)")
        for part in self._parts:
            args = (part.lanes, part.groups, part.W, part.G, self.k > 0, self.done, self.x0,
                    self.status, out, ok)  # fmt: skip
            core_function("read_states", len(part.lanes), args, lean=self.lean)(*args)
        return out, ok

    def set_law_state(self, j: int, values: FloatArray) -> None:
        """Write the law's state array ``S[j]`` of every run from outside (compiled).

        The input path of :class:`stratoship.control.external.External`: ``values[run]``
        becomes run ``run``'s rows of ``S[j]`` (the force of its next sample), read when
        the batch next :meth:`advance` s.

        Parameters
        ----------
        j : int
            Which of the law's state arrays (``0 <= j < len(LawPack.state_rows)``).
        values : numpy.ndarray, shape (n_runs, rows)
            C float64 array; its first ``min(rows, state_rows[j])`` columns are written.
        """
        n_runs = self.x0.shape[0]
        if not 0 <= j < len(self.pack.state_rows):
            raise ValueError(f"j must name one of the law's {len(self.pack.state_rows)} "
                             f"state arrays, got {j!r}")  # fmt: skip
        if (values.ndim != 2 or values.shape[0] != n_runs or values.dtype != np.float64
                or not values.flags.c_contiguous):  # fmt: skip
            raise ValueError(f"values must be a C float64 array of shape ({n_runs}, rows), "
                             f"got {values.dtype} {values.shape}")  # fmt: skip
        for part in self._parts:
            args = (part.lanes, part.groups, part.S[j], values)
            core_function("write_law_state", len(part.lanes), args, lean=self.lean)(*args)

    def result(self) -> BatchArrays:
        """The batch's outputs (after the last sample).

        Raises
        ------
        ValueError
            If the batch has not reached the end of its horizon.
        """
        if not self.done:
            raise ValueError(
                f"the batch is at sample {self.k} of {self.n_steps}; advance() it to the end"
            )
        every = self.grid.every
        n_rows = self.traj.shape[1]
        t = (
            np.arange(n_rows, dtype=np.float64) * (self.grid.dt * every)
            if every > 0
            else np.zeros(0)
        )
        return BatchArrays(
            t=t, trajectories=self.traj, metrics=self.met, status=self.status, steps=self.steps,
            channels=self.channels, actuator_metrics=self.act_met if self.act.on else None,
        )  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


def start_batch(
    *,
    plant: Sequence[AirshipParams] | npt.ArrayLike,
    nominal: AirshipParams,
    controller: ControlLaw,
    aero: AeroModel,
    disturbance: Disturbance,
    eta0: npt.ArrayLike,
    nu0: npt.ArrayLike,
    eta_d: npt.ArrayLike,
    rho: float,
    duration: float,
    dt: float = 0.01,
    substeps: int = 1,
    wind: Wind | tuple[float, float] = (0.0, 0.0),
    limits: Limits | None = None,
    tolerances: Tolerances | None = None,
    save: SavePolicy | None = None,
    parallel: bool = True,
    reference: Reference | None = None,
    origin: npt.ArrayLike | None = None,
    start: npt.ArrayLike | None = None,
    seed: int = 0,
    runs: npt.ArrayLike | None = None,
    actuators: ActuatorLayout | None = None,
) -> Batch:
    """A batch of closed-loop runs, ready to :meth:`Batch.advance`.

    Parameters
    ----------
    plant : sequence of AirshipParams, or array_like of shape (n_runs, 9)
        The true airship of each run.
    nominal : AirshipParams
        The controller's nominal model (M_hat, N_hat).
    controller : ControlLaw
        The control law (shared by all runs; its state starts from its ``init``).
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
    wind : Wind or tuple of 2 floats
        The wind (:class:`stratoship.wind.Wind`), or a constant earth-frame wind (x, y),
        m/s.
    limits : Limits, optional
        Actuator limits and divergence thresholds.
    tolerances : Tolerances, optional
        Settling tolerances.
    save : SavePolicy, optional
        :class:`Trajectories` (default, every sample of every run, or of the runs it
        names) or :class:`MetricsOnly`.
    parallel : bool
        Spread the runs over all cores (default); ``False`` runs them on the calling thread
        with the GIL released (for task runners such as Dask that own the cores). The
        results are the same bit for bit.
    reference : Reference, optional
        What the runs follow (default: their target, held). A moving reference is laid out
        about ``origin``; each run follows it shifted by its ``eta_d - origin``.
    origin : array_like, shape (3,), optional
        The scenario's target, about which a moving reference is laid out (default: run
        0's ``eta_d``).
    start : array_like, shape (6,), optional
        The initial state ``[x, y, psi, u, v, r]`` a reference that reads one
        (``reference.needs_start``: the reference model, waypoints) starts from; every run
        flies the same table shifted by its ``eta_d - origin`` (default: run 0's ``eta0``,
        ``nu0``).
    seed : int
        The campaign's root seed; with ``runs``, it gives each run its own turbulence
        (:func:`stratoship.wind.run_keys`), the same in any batch and under any law.
    runs : array_like of int, shape (n_runs,), optional
        The campaign's index of each run (default ``0 .. n_runs - 1``).
    actuators : ActuatorLayout, optional
        The propellers and fins that make the force (docs/actuators.md): the law's force,
        clipped to ``limits.tau_max``, is allocated to them at each sample and the plant
        feels what they deliver from their states. Default none: the clipped force acts
        directly, as always.

    Returns
    -------
    Batch
    """
    limits = Limits() if limits is None else limits
    tolerances = Tolerances() if tolerances is None else tolerances
    save = Trajectories() if save is None else save
    reference = FixedTarget() if reference is None else reference
    if not isinstance(controller, ControlLaw):
        raise TypeError(f"controller must be a ControlLaw, got {type(controller).__name__}")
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
    keep = getattr(save, "runs", None)
    require_batch_memory(runs=n_runs, n_steps=n_steps, substeps=substeps, every=save.every,
                         kept=None if keep is None else len(keep))  # fmt: skip
    tracking = bool(reference.tracking)
    if tracking:
        o = eta_d_a[0].copy() if origin is None else _as_rows("origin", origin, 1, 3)[0]
        times = np.arange(n_steps + 1, dtype=np.float64) * dt
        if reference.needs_start:
            x_start = x0[0] if start is None else _as_rows("start", start, 1, 6)[0]
            table = reference.table(times, o, eta0=x_start[0:3], nu0=x_start[3:6])
        else:
            table = reference.table(times, o)
        ref_tab = np.ascontiguousarray(table, dtype=np.float64)
        lane_eta_d = np.ascontiguousarray(eta_d_a - o)  # each run's offset from the path
        ref_origin: tuple[float, float, float] = (float(o[0]), float(o[1]), float(o[2]))
    else:
        ref_tab = np.zeros((1, 9))
        lane_eta_d = eta_d_a
        ref_origin = (float(eta_d_a[0, 0]), float(eta_d_a[0, 1]), float(eta_d_a[0, 2]))
    ctx = LawContext(
        nominal=nominal, aero=aero, rho=float(rho), dt=float(dt), eta_d=ref_origin,
        tracking=tracking,
    )  # fmt: skip
    pack = controller.pack(ctx)
    if not isinstance(pack, LawPack):
        raise TypeError(f"law {controller.name!r}: pack() must return a LawPack, got {pack!r}")
    every = save.every
    slots = np.full(n_runs, -1, dtype=np.int64)
    if every > 0:
        if keep is None:
            slots[:] = np.arange(n_runs)
        else:
            for i, run in enumerate(keep):
                if not 0 <= run < n_runs:
                    raise ValueError(f"save.runs must be run indices < {n_runs}, got {run!r}")
                slots[run] = i
    n_kept = int(np.count_nonzero(slots >= 0)) if every > 0 else n_runs
    aero_pack = aero.pack()
    model = Model(
        nominal.to_array(), float(rho), int(aero_pack.kind),
        np.ascontiguousarray(aero_pack.coefficients, dtype=np.float64),
        np.ascontiguousarray(aero_pack.table, dtype=np.float64),
        np.array(limits.tau_max, dtype=np.float64),
    )  # fmt: skip
    signals = _signals(
        wind, disturbance, tracking, ref_tab, float(dt), int(n_steps), int(substeps), seed,
        np.arange(n_runs) if runs is None else runs, n_runs,
        station=bool(getattr(reference, "station", False)), vane=vane_gain(reference, float(dt)),
    )  # fmt: skip
    grid = Grid(
        float(dt), int(n_steps), int(substeps), int(every), float(limits.max_speed),
        float(limits.max_yaw_rate), float(tolerances.position), float(tolerances.yaw),
    )  # fmt: skip
    plants = np.array(plant_arr, dtype=np.float64, order="C", copy=True)  # writable, as _as_rows
    return Batch(
        law=controller, pack=pack, x0=x0, eta_d=lane_eta_d, plant=plants, model=model,
        signals=signals, grid=grid, slots=slots, n_kept=n_kept, parallel=parallel,
        actuators=actuators,
    )  # fmt: skip


def run_batch(**kwargs: Any) -> BatchArrays:
    """Simulate a batch of closed-loop runs in the law's compiled kernel.

    Takes the keyword arguments of :func:`start_batch`; simulates the whole horizon.

    Returns
    -------
    BatchArrays
    """
    return start_batch(**kwargs).advance().result()
