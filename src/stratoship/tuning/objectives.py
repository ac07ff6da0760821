"""What a tuning trial minimises: objectives over a paired campaign, constraints, penalties.

A trial runs ``R`` airships (the same ``R`` draws for every trial) and reduces their
metrics to one number per objective (docs/tuning.md)::

    J_raw      = the objective over the runs that completed their horizon
    J          = J_raw + J_ref * P * (failed + sum_c violation_c)
    violation_c = mean over the runs of max(0, g_c / limit_c - 1)

``failed`` is the fraction of runs that diverged or left the envelope, ``g_c`` a run's
constraint value (its peak airspeed, say) and ``limit_c`` the user's limit; ``P`` is the
penalty weight (``--penalty``, default 10) and ``J_ref`` the scale of the objective: its
value for the scenario's own gains on the same draws (the "defaults" trial), so that a
penalty of 1 costs as much as the defaults' whole objective. A run that never settles
counts the horizon as its settling time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "CONSTRAINTS",
    "OBJECTIVES",
    "Constraint",
    "Objective",
    "TrialScore",
    "score",
]

FloatArray = npt.NDArray[np.float64]
Metrics = Mapping[str, FloatArray]


@dataclass(frozen=True)
class Objective:
    """One scalar objective (minimised).

    Attributes
    ----------
    name : str
        CLI name (``--objective NAME``).
    unit : str
        Its unit, as tables show it.
    description : str
        One line for ``--help`` and the report.
    per_run : callable
        ``(metrics, duration) -> (n_runs,)`` array: each run's value.
    reduce : callable
        ``(values of the completed runs) -> float``.
    """

    name: str
    unit: str
    description: str
    per_run: Callable[[Metrics, float], FloatArray]
    reduce: Callable[[FloatArray], float] = field(default=lambda v: float(np.mean(v)))


def _settling(m: Metrics, duration: float) -> FloatArray:
    ts = np.asarray(m["settling_time"], dtype=np.float64)
    return np.where(np.isfinite(ts), ts, duration)  # never settled: the whole horizon


def _sum(*names: str) -> Callable[[Metrics, float], FloatArray]:
    def per_run(m: Metrics, duration: float) -> FloatArray:
        del duration
        return np.asarray(sum(np.asarray(m[n], dtype=np.float64) for n in names))

    return per_run


def _final_error(m: Metrics, duration: float) -> FloatArray:
    del duration
    return np.hypot(np.asarray(m["final_e_x"]), np.asarray(m["final_e_y"]))


def _p95(values: FloatArray) -> float:
    return float(np.percentile(values, 95.0))


#: The objectives by CLI name.
OBJECTIVES: Final[dict[str, Objective]] = {
    o.name: o
    for o in (
        Objective("settling-mean", "s", "mean settling time (the horizon if never settled)",
                  _settling),
        Objective("settling-p95", "s", "95th percentile of the settling time", _settling,
                  _p95),
        Objective("itae", "m s^2", "mean position ITAE, itae_x + itae_y",
                  _sum("itae_x", "itae_y")),
        Objective("iae", "m s", "mean position IAE, iae_x + iae_y", _sum("iae_x", "iae_y")),
        Objective("effort", "N s", "mean force effort, effort_u + effort_v",
                  _sum("effort_u", "effort_v")),
        Objective("final-error", "m", "mean final position error",
                  _final_error),
    )
}  # fmt: skip


@dataclass(frozen=True)
class Constraint:
    """A limit on a per-run value, enforced by a penalty.

    Attributes
    ----------
    name : str
        As trials.csv names its column (``peak_airspeed``).
    option : str
        The CLI option that sets its limit.
    unit : str
    per_run : callable
        ``metrics -> (n_runs,)``.
    """

    name: str
    option: str
    unit: str
    per_run: Callable[[Metrics], FloatArray]


#: The constraints by name.
CONSTRAINTS: Final[dict[str, Constraint]] = {
    c.name: c
    for c in (
        Constraint("peak_airspeed", "--max-airspeed", "m/s",
                   lambda m: np.asarray(m["peak_airspeed"], dtype=np.float64)),
        Constraint("peak_force", "--max-force", "N",
                   lambda m: np.maximum(np.asarray(m["peak_tau_u"]), np.asarray(m["peak_tau_v"]))),
        Constraint("chatter_force", "--max-chatter", "N/s",
                   lambda m: np.asarray(m["chatter_tau_u"]) + np.asarray(m["chatter_tau_v"])),
        Constraint("final_position_error", "--max-final-error", "m",
                   lambda m: np.hypot(np.asarray(m["final_e_x"]), np.asarray(m["final_e_y"]))),
        Constraint("final_yaw_error", "--max-final-yaw", "rad",
                   lambda m: np.abs(np.asarray(m["final_e_psi"], dtype=np.float64))),
    )
}  # fmt: skip


@dataclass(frozen=True)
class TrialScore:
    """A trial's numbers (one row of trials.csv).

    Attributes
    ----------
    values : tuple of float
        The penalised objectives ``J`` (what the study minimises), one per objective.
    raw : tuple of float
        ``J_raw`` per objective (NaN if every run failed).
    failed : float
        Fraction of runs that did not complete their horizon.
    violations : dict of str to float
        ``violation_c`` per constrained quantity.
    peaks : dict of str to float
        The largest value of each constrained quantity over the completed runs.
    """

    values: tuple[float, ...]
    raw: tuple[float, ...]
    failed: float
    violations: dict[str, float]
    peaks: dict[str, float]


def score(
    metrics: Metrics,
    ok: npt.ArrayLike,
    *,
    objectives: Sequence[str],
    duration: float,
    limits: Mapping[str, float],
    reference: Sequence[float] | None,
    penalty: float,
) -> TrialScore:
    """Reduce one trial's runs to its objectives (the module docstring's formula).

    Parameters
    ----------
    metrics : mapping of str to numpy.ndarray, each (n_runs,)
        The campaign's metrics (:data:`stratoship.METRIC_NAMES`).
    ok : array_like of bool, shape (n_runs,)
        Which runs completed their horizon.
    objectives : sequence of str
        Keys of :data:`OBJECTIVES`.
    duration : float
        The horizon, s (a run that never settles counts it).
    limits : mapping of str to float
        Limits of the constrained quantities (keys of :data:`CONSTRAINTS`).
    reference : sequence of float, optional
        ``J_ref`` per objective; None for the defaults trial itself, whose ``J_raw`` is its
        own scale.
    penalty : float
        ``P`` (>= 0).

    Returns
    -------
    TrialScore
    """
    good = np.asarray(ok, dtype=bool)
    n = good.shape[0]
    failed = float(np.mean(~good)) if n else 1.0
    violations: dict[str, float] = {}
    peaks: dict[str, float] = {}
    for name in sorted(limits):
        g = CONSTRAINTS[name].per_run(metrics)[good]
        excess = np.maximum(0.0, g / limits[name] - 1.0)
        violations[name] = float(np.sum(np.nan_to_num(excess, nan=0.0))) / n if n else 0.0
        peaks[name] = float(np.nanmax(g)) if g.size and np.any(np.isfinite(g)) else math.nan
    burden = failed + sum(violations.values())
    raw, values = [], []
    for i, name in enumerate(objectives):
        obj = OBJECTIVES[name]
        v = obj.per_run(metrics, duration)[good]
        v = v[np.isfinite(v)]
        j_raw = obj.reduce(v) if v.size else math.nan
        scale = j_raw if reference is None else reference[i]
        if not (math.isfinite(scale) and scale > 0.0):
            scale = 1.0  # an objective whose defaults score nothing: its own unit
        base = j_raw if math.isfinite(j_raw) else scale
        raw.append(j_raw)
        values.append(base + scale * penalty * burden)
    return TrialScore(tuple(values), tuple(raw), failed, violations, peaks)
