"""What a simulation is configured with and what it returns: the engine's plain data types.

These types carry no compiled code, so the slow NumPy reference path
(:mod:`stratoship.reference`), the metrics and the results use them without importing the
kernel they check.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "ACTUATOR_CHANNELS",
    "ACTUATOR_METRICS",
    "CHANNELS",
    "METRIC_NAMES",
    "STATION_METRICS",
    "STATION_RADII",
    "WIND_METRICS",
    "Actuation",
    "ActuatorScratch",
    "BatchArrays",
    "Grid",
    "Limits",
    "MetricsOnly",
    "Model",
    "SavePolicy",
    "Signals",
    "Status",
    "Tolerances",
    "Trajectories",
    "actuator_channels",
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


#: Logged signals, one column each, in this order (SI units; e is eta - eta_d(t), psi
#: wrapped; s is the law's sliding variable or the signal it reports in its place; wind_x,
#: wind_y the earth-frame wind at the airship, airspeed ``|nu - nu_w|``, turb_u, turb_v the
#: body-axis turbulence, all at the sample).
CHANNELS: Final[tuple[str, ...]] = (
    "x", "y", "psi", "u", "v", "r",
    "tau_u", "tau_v", "tau_r",
    "a_x", "a_y", "a_psi",
    "s_x", "s_y", "s_psi",
    "V",
    "f_hat_x", "f_hat_y", "f_hat_psi",
    "f_x", "f_y", "f_psi",
    "e_x", "e_y", "e_psi",
    "wind_x", "wind_y", "airspeed", "turb_u", "turb_v",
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
    "wind_mean", "wind_max", "turbulence_sigma", "peak_airspeed",
    "within_1km", "within_5km", "p95_excursion", "max_excursion",
)  # fmt: skip
#: The channels every scenario with an ``[actuators]`` layout adds after :data:`CHANNELS`,
#: before the per-actuator ones of :func:`actuator_channels`: the law's demand ``tau_cmd_*``
#: (after the force mapping and the ``tau_max`` clip; ``tau_*`` is then the force the
#: propellers and fins deliver from their states), the allocation's residual ``alloc_res_*``
#: (demand minus the force its commands make), ``saturated`` (1 where the allocation could
#: not meet the demand) and ``power``, the total shaft power, W.
ACTUATOR_CHANNELS: Final[tuple[str, ...]] = (
    "tau_cmd_u", "tau_cmd_v", "tau_cmd_r",
    "alloc_res_u", "alloc_res_v", "alloc_res_r",
    "saturated", "power",
)  # fmt: skip
#: The per-run metrics of a scenario with actuators (absent without): the fraction of the
#: controller samples where the allocation was saturated, the largest delivered
#: ``|T| / T_max`` over the propellers and the run, the shaft energy of the run and the
#: same as energy per day (mean power over 24 h), kWh, and the peak shaft power, kW.
ACTUATOR_METRICS: Final[tuple[str, ...]] = (
    "saturated_fraction", "peak_thrust_fraction", "energy_kwh", "energy_per_day_kwh",
    "peak_power_kw",
)  # fmt: skip

#: The metrics of the wind met (docs/wind.md); a still-air study (the paper's) leaves them
#: out of its tables.
WIND_METRICS: Final[tuple[str, ...]] = ("wind_mean", "wind_max", "turbulence_sigma",
                                        "peak_airspeed")  # fmt: skip
#: The station-keeping metrics (docs/guidance.md): the fractions of the time within 1 km
#: and 5 km of the target, the 95th percentile (estimated online by the P-square algorithm,
#: only for a watch-circle reference; NaN otherwise) and the maximum of the horizontal
#: excursion ``|(e_x, e_y)|``, m; a positioning study (the paper's) leaves them out.
STATION_METRICS: Final[tuple[str, ...]] = ("within_1km", "within_5km", "p95_excursion",
                                           "max_excursion")  # fmt: skip
#: The radii of ``within_1km`` and ``within_5km``, m.
STATION_RADII: Final[tuple[float, float]] = (1000.0, 5000.0)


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
    """Keep every ``every``-th controller sample of every logged signal (1 = all).

    Parameters
    ----------
    every : int
        Controller samples between kept rows (>= 1).
    runs : tuple of int, optional
        The runs (indices in the batch) whose trajectories are kept; default every run.
        The others keep their metrics only.
    """

    every: int = 1
    runs: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 1:
            raise ValueError(f"save.every must be an integer >= 1, got {self.every!r}")
        if self.runs is not None:
            runs = tuple(self.runs)
            if any(isinstance(r, bool) or not isinstance(r, int) or r < 0 for r in runs):
                raise ValueError(f"save.runs must be run indices >= 0, got {list(runs)!r}")
            if len(set(runs)) != len(runs):
                raise ValueError(f"save.runs lists a run twice: {list(runs)!r}")
            object.__setattr__(self, "runs", runs)


@dataclass(frozen=True, slots=True)
class MetricsOnly(SavePolicy):
    """Keep the online metrics only (memory independent of the horizon)."""

    every: int = 0


@dataclass(frozen=True, slots=True)
class BatchArrays:
    """Raw output of :func:`stratoship.engine.run_batch`.

    Attributes
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Times of the kept rows, s.
    trajectories : numpy.ndarray, shape (n_runs, n_rows, len(channels))
        Logged signals (``n_rows = 0`` under :class:`MetricsOnly`); NaN after a failure.
    metrics : numpy.ndarray, shape (n_runs, len(METRIC_NAMES))
    status : numpy.ndarray of int8, shape (n_runs,)
    steps : numpy.ndarray of int64, shape (n_runs,)
        Plant steps completed (``n_steps`` for a run that finished).
    channels : tuple of str
        The columns of ``trajectories``: :data:`CHANNELS`, then, with actuators, those of
        :func:`actuator_channels`.
    actuator_metrics : numpy.ndarray, shape (n_runs, len(ACTUATOR_METRICS)), optional
        With actuators, :data:`ACTUATOR_METRICS` of each run; None without.
    """

    t: FloatArray
    trajectories: FloatArray
    metrics: FloatArray
    status: npt.NDArray[np.int8]
    steps: npt.NDArray[np.int64]
    channels: tuple[str, ...] = CHANNELS
    actuator_metrics: FloatArray | None = None


def actuator_channels(propellers: tuple[str, ...], fins: tuple[str, ...]) -> tuple[str, ...]:
    """The logged channels of a scenario with actuators, after :data:`CHANNELS`.

    Parameters
    ----------
    propellers, fins : tuple of str
        The actuators' names, in layout order.

    Returns
    -------
    tuple of str
        :data:`ACTUATOR_CHANNELS`, then per propeller ``thrust_cmd_<name>``,
        ``thrust_<name>`` (N), ``angle_cmd_<name>``, ``angle_<name>`` (rad; commanded, then
        delivered by the actuator's state), then per fin ``delta_<name>`` (rad).
    """
    out = list(ACTUATOR_CHANNELS)
    for name in propellers:
        out += [f"thrust_cmd_{name}", f"thrust_{name}", f"angle_cmd_{name}", f"angle_{name}"]
    out += [f"delta_{name}" for name in fins]
    return tuple(out)


# ----------------------------------------------------------------- the kernel's inputs

#: The controller's model, shared by every run of a batch: ``p_hat`` (9, nominal
#: parameters), ``rho`` (kg/m^3), the packed aerodynamics (``aero_kind``, ``aero_c`` (4,),
#: ``aero_table`` (3, n)) and the actuator limits ``tau_max`` (3, N, N, N m).
Model = namedtuple("Model", ["p_hat", "rho", "aero_kind", "aero_c", "aero_table", "tau_max"])
#: What depends on time only, and the wind: ``tau_d`` at the RK4 stage times (``dist_tab``,
#: (2 n_steps substeps + 1, 3)); the reference: ``tracking`` (bool) and ``ref_tab``
#: ((n_steps + 1, 9): eta_d, eta_d_dot, eta_d_ddot at the controller samples; one row of
#: zeros for a fixed target); the wind: ``wind_on`` (False: no wind at all, the still-air
#: equations), ``wind_tab`` (the spatially uniform part ``[w_x, w_y, dw_x/dt, dw_y/dt]``
#: at the RK4 stage times, or one row for a constant wind: ``wind_full``), the turbulence
#: (``turb_on``; ``turb_par`` = (sigma, L, V_min, 0); ``turb_every``, controller steps per
#: turbulence sample), each run's noise key ``wind_keys`` (n_runs, uint64) and the wind
#: field (``field_on``; ``fields``, (n_runs, nx, ny, nt, 2) m/s; ``field_grid`` = (x0, dx,
#: nx, y0, dy, ny, t0, dt, nt), m and s); ``station``: estimate the 95th percentile of the
#: excursion (a watch-circle reference); ``vane_gain``, ``vane_min``: a weathervaning
#: watch circle's filter gain per sample (0: the heading is the target's) and the filtered
#: wind below which its heading is held, m/s (:class:`stratoship.guidance.WatchCircle`).
Signals = namedtuple(
    "Signals",
    ["dist_tab", "tracking", "ref_tab", "wind_on", "wind_tab", "wind_full", "turb_on",
     "turb_par", "turb_every", "wind_keys", "field_on", "fields", "field_grid", "station",
     "vane_gain", "vane_min"],
)  # fmt: skip
#: The actuators, shared by every run of a batch (``on`` False: none, the ``tau_max`` clip
#: only, and every other field an empty placeholder of the same numba type): ``pack`` the
#: layout packed for the allocation (:class:`stratoship.actuators.AllocationPack`), ``dyn``
#: the propellers' dynamics (:class:`stratoship.actuators.DynamicsPack`), ``prop`` (4,
#: n_propellers: x, y (m), disk area (m^2), propulsive efficiency) and ``fin`` (2, n_fins:
#: arm x (m), ``S C_L_delta`` (m^2/rad)).
Actuation = namedtuple("Actuation", ["on", "pack", "dyn", "prop", "fin"])
#: One thread's scratch for the compiled allocation: the workspace
#: (:class:`stratoship.actuators.AllocationWorkspace`) and the output arrays of
#: :func:`stratoship.actuators.kernels.allocate_lane` (``f``, ``thrust``, ``angle``,
#: ``delta``, ``tau``) and its ``alpha_prev``; for the rate-aware second allocation
#: (:mod:`stratoship.actuators.allocation`), the thread's own angle pack ``apack``
#: (:func:`stratoship.actuators.allocation.angle_pack`, rewritten at every call), its
#: workspace ``aws`` and forces ``af``.
ActuatorScratch = namedtuple(
    "ActuatorScratch",
    ["ws", "f", "thrust", "angle", "delta", "tau", "alpha_prev", "apack", "aws", "af"],
)
#: The time grid, the divergence limits, the tolerances and the save policy.
Grid = namedtuple(
    "Grid",
    ["dt", "n_steps", "substeps", "every", "max_speed", "max_yaw_rate", "pos_tol", "yaw_tol"],
)
