"""Reproduction of Yang (2019), Section 4: runs, figures, tables and a claim-by-claim report.

:func:`reproduce` runs the three laws of the paper (SMC, NTSMC and FLS-FTSMC) on one perturbed
airship (run 0 of the seed, the same airship for every law), saves the full trajectories,
redraws the paper's Fig. 4 and Fig. 5, tabulates the metrics of the three laws, runs a Monte
Carlo robustness campaign over ``runs`` perturbed airships per law, and writes ``report.md``:
every claim of the abstract and of Section 4, what was measured and whether it holds. Last,
after all of that (which it leaves as it was), it flies every registered law but ``none`` on
the same airship and the same Monte Carlo runs (:mod:`stratoship.study.compare`), with the
scenario's gains (the project's defaults for the laws the paper does not study), and appends
a section on them to the report.

Every number of the tables and of the report is computed from what was saved: the
trajectories are read back from their CSV files (written with 17 significant digits, so the
round trip is exact) and the robustness table from the per-run CSV file; the laws the paper
does not study are measured on the engine's output in memory (their trajectories and runs
are not saved), with the same functions. Nothing is tuned
here: the gains and choices are the scenario's, and the verdict rules are fixed below
(:data:`SETTLING_BAND_SMC`, :data:`SETTLING_BAND_FLS`, ...), stated in the report beside
every verdict.

Files written in ``out`` (:func:`reproduce` returns their paths)::

    scenario.toml                     the scenario, readable by --scenario
    trajectory_<law>.csv              t and every channel of stratoship.engine.CHANNELS
    metrics_<law>.json                status, true parameters and the engine's metrics
    fig4.png, fig4_acceleration.png   SMC (the paper's Fig. 4); its command a and f
    fig5.png, fig5_acceleration.png   FLS-FTSMC (Fig. 5); its command a, f and f_hat
    fig_ntsmc.png                     NTSMC (no figure in the paper)
    comparison.png                    the error norms of the three laws
    comparison.csv, comparison.md     the metrics, one column per law
    robustness_runs.csv               the Monte Carlo campaign, one row per run
    robustness.csv, robustness.md     its summary, one column per law
    sensitivity.csv, sensitivity.md   run 0 with alpha and the FLS settings varied
    report.md                         the claims, the measurements and the verdicts
    all_laws.csv, all_laws.md         every registered law but none: run 0 and the Monte
                                      Carlo summary, one column per law
    all_laws.png                      their position errors (run 0) and peak speeds
"""

from __future__ import annotations

import csv
import json
import math
import platform
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final, Literal

import numpy as np
import numpy.typing as npt

from stratoship.control import FLSFTSMC, NTSMC, SMC, Controller, FuzzyApproximator
from stratoship.control.registry import law_class
from stratoship.engine import CHANNELS, METRIC_NAMES, MetricsOnly, Status, Trajectories
from stratoship.engine.config import STATION_METRICS, WIND_METRICS
from stratoship.metrics import DERIVED_NAMES, derived, from_trajectory
from stratoship.result import SimulationResult
from stratoship.scenario import Scenario
from stratoship.simulate import simulate
from stratoship.study.compare import (
    MONTE_CARLO_NAMES,
    SETTLED_POSITION,
    SETTLED_YAW,
    compared_laws,
    law_label,
    monte_carlo_summary,
    plot_laws,
)

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = [
    "ALL_LAWS_RUN0",
    "LAWS",
    "LAW_LABELS",
    "Claim",
    "comparison_metrics",
    "decay_rates",
    "fls_approximation",
    "load_trajectory",
    "lyapunov_check",
    "reproduce",
    "robustness_summary",
    "sensitivity",
    "switching_rates",
]

FloatArray = npt.NDArray[np.float64]
Verdict = Literal["holds", "partly", "does not hold"]

#: The laws of the study, in the order of the tables.
LAWS: Final[tuple[str, str, str]] = ("smc", "ntsmc", "fls-ftsmc")
#: Names used in the tables and the report.
LAW_LABELS: Final[dict[str, str]] = {"smc": "SMC", "ntsmc": "NTSMC", "fls-ftsmc": "FLS-FTSMC"}

#: "settling ~150 s" (Fig. 4) read as this band, s.
SETTLING_BAND_SMC: Final[tuple[float, float]] = (100.0, 200.0)
#: "~50-100 s" (Fig. 5) read as this band, s.
SETTLING_BAND_FLS: Final[tuple[float, float]] = (50.0, 100.0)
#: Error levels (m) of the two decades whose decay rates tell exponential from finite time.
DECADES: Final[tuple[float, float, float]] = (100.0, 10.0, 1.0)
#: Decay-rate ratio (last decade / previous) counted as exponential (ratio 1 in theory).
EXPONENTIAL_RATIO: Final[tuple[float, float]] = (0.8, 1.25)
#: Decay-rate ratio above which the decay accelerates: the finite-time signature
#: (theory for e_dot = -(lambda e)^(q/p): 10^(1 - q/p) = 2.51 for p = 5, q = 3).
FINITE_TIME_RATIO: Final = 1.5
#: Measured / predicted finite time counted as agreeing with (28).
FORMULA28_BAND: Final[tuple[float, float]] = (0.8, 1.25)
#: Sign changes of s per second after reaching counted as visible chattering.
CHATTER_RATE: Final = 1.0
#: The FLS "approximates f" on an axis if the correlation is at least this ...
FLS_MIN_CORRELATION: Final = 0.9
#: ... and the RMS error at most this fraction of the RMS of f.
FLS_MAX_NRMSE: Final = 0.5
#: Window of the moving average that shows the slow part of f, s.
FLS_SMOOTHING: Final = 1.0
#: Monte Carlo success rate counted as robust (holds) or partly robust.
ROBUST_RATE: Final[tuple[float, float]] = (0.95, 0.5)
#: Real stratospheric airships: cruise speeds (m/s) and thrust (N).
REAL_SPEED: Final[tuple[float, float]] = (10.0, 25.0)
REAL_THRUST: Final[tuple[float, float]] = (1000.0, 2000.0)
#: Fineness ratio of the hull used to estimate its length from the volume K.
HULL_FINENESS: Final = 3.0

_AXES: Final[tuple[str, str, str]] = ("x", "y", "psi")
_BODY: Final[tuple[str, str, str]] = ("u", "v", "r")
_COMPARISON_HEAD: Final[tuple[str, ...]] = ("metric", "unit", "description")


# --------------------------------------------------------------------------- units and labels


def _unit(name: str) -> str:
    """SI unit of a metric of the comparison table."""
    yaw = name.endswith("_psi") or name.endswith("_r")
    table = {
        "settling_time": "s",
        "reach_time": "s",
        "zero_time": "s",
        "ts_measured": "s",
        "ts_pred28": "s",
        "ts_pred_tol": "s",
        "e_reach": "rad" if yaw else "m",
        "final_e": "rad" if yaw else "m",
        "iae": "rad s" if yaw else "m s",
        "ise": "rad^2 s" if yaw else "m^2 s",
        "itae": "rad s^2" if yaw else "m s^2",
        "effort": "N m s" if yaw else "N s",
        "chatter_a": "rad/s^3" if yaw else "m/s^3",
        "chatter_tau": "N m/s" if yaw else "N/s",
        "peak_tau": "N m" if yaw else "N",
        "peak_speed": "m/s",
        "final_position_error": "m",
        "effort_total": "mixed (N s + N m s)",
        "effort_force": "N s",
        "switch_rate": "1/s",
        "decay_rate": "1/s",
        "decay_ratio": "-",
        "fls_rms": "rad/s^2" if yaw else "m/s^2",
        "fls_slow_rms": "rad/s^2" if yaw else "m/s^2",
        "fls_peak": "rad/s^2" if yaw else "m/s^2",
        "fls": "-",
        "lyapunov": "-",
        "peak_a": "rad/s^2" if yaw else "m/s^2",
    }
    for prefix in sorted(table, key=len, reverse=True):
        if name == prefix or name.startswith(prefix + "_"):
            return table[prefix]
    return "-"


_DESCRIPTIONS: Final[dict[str, str]] = {
    "settling_time": "first time after which |e_xy| <= position tol and |e_psi| <= yaw tol",
    "reach_time": "time when s_i first changes sign (all three axes for the total)",
    "e_reach": "|e_i| when s_i is reached",
    "zero_time": "first time after reaching with |e_i| <= tol_i",
    "iae": "integral of |e_i|",
    "ise": "integral of e_i^2",
    "itae": "integral of t |e_i|",
    "effort": "integral of |tau_i|",
    "chatter_a": "chattering index of the command a_i: total variation / horizon",
    "chatter_tau": "chattering index of the force tau_i: total variation / horizon",
    "peak_speed": "max sqrt(u^2 + v^2)",
    "peak_tau": "max |tau_i|",
    "final_e": "error at the end of the horizon",
    "final_position_error": "hypot(final_e_x, final_e_y)",
    "ts_measured": "zero_time_i - reach_time_i (time on the surface to |e_i| <= tol_i)",
    "ts_pred28": "formula (28): time on the surface to exact zero error",
    "ts_pred_tol": "predicted time on the surface to |e_i| = tol_i ((28); SMC: ln(e_r/tol)/alpha)",
    "effort_total": "effort_u + effort_v + effort_r",
    "effort_force": "effort_u + effort_v",
    "chatter_a_xy": "chatter_a_x + chatter_a_y",
    "chatter_tau_uv": "chatter_tau_u + chatter_tau_v",
    "switch_rate": "sign changes of s_i per second after reaching",
    "decay_rate_100_10": "ln(10) / time for |e_i| to fall from 100 m to 10 m",
    "decay_rate_10_1": "ln(10) / time for |e_i| to fall from 10 m to 1 m",
    "decay_ratio": "decay_rate_10_1 / decay_rate_100_10 (1: exponential; > 1: finite time)",
    "peak_a": "max |a_i| (the paper's plotted 'control input' in the acceleration reading)",
    "lyapunov_decrease": "fraction of steps before all surfaces are reached with V_(k+1) <= V_k",
}


def _describe(name: str) -> str:
    for prefix in sorted(_DESCRIPTIONS, key=len, reverse=True):
        if name == prefix or name.startswith(prefix + "_"):
            return _DESCRIPTIONS[prefix]
    return ""


def _fmt(value: float, digits: int = 4) -> str:
    """A number for the Markdown tables: ``digits`` significant digits, ``n/a`` for NaN."""
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0.0:
        return "0"
    magnitude = abs(value)
    if magnitude >= 1e5 or magnitude < 1e-3:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"


def _fmt_time(value: float) -> str:
    """A time for the report: two decimals and the unit, ``n/a`` if not reached."""
    return f"{value:.2f} s" if math.isfinite(value) else "n/a (not reached)"


# --------------------------------------------------------------------------- trajectories


def _read_csv(path: Path) -> pd.DataFrame:
    """Read a CSV with exact (round-trip) float parsing on every pandas version."""
    import pandas as pd

    if int(pd.__version__.split(".")[0]) < 3:  # pandas 3 parses round-trip by default
        return pd.read_csv(path, float_precision="round_trip")
    return pd.read_csv(path)


def _save_trajectory(result: SimulationResult, path: Path) -> Path:
    """Write ``t`` and every channel with 17 significant digits (an exact round trip)."""
    result.to_dataframe().to_csv(path, index=False, float_format="%.17g")
    return path


def load_trajectory(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Read a trajectory CSV written by :func:`reproduce`.

    Parameters
    ----------
    path : str or Path
        A ``trajectory_<law>.csv`` file: a column ``t`` then the channels of
        :data:`stratoship.engine.CHANNELS`.

    Returns
    -------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s.
    data : numpy.ndarray, shape (n_rows, len(CHANNELS))
        The channels in the order of :data:`~stratoship.engine.CHANNELS`, SI units.

    Raises
    ------
    ValueError
        If the columns are not ``t`` followed by the channels.
    """
    frame = _read_csv(Path(path))
    expected = ["t", *CHANNELS]
    if list(frame.columns) != expected:
        raise ValueError(f"{path}: columns must be {expected}, got {list(frame.columns)}")
    values = frame.to_numpy(dtype=np.float64)
    return np.ascontiguousarray(values[:, 0]), np.ascontiguousarray(values[:, 1:])


def _channel(data: FloatArray, name: str) -> FloatArray:
    return np.asarray(data[:, CHANNELS.index(name)], dtype=np.float64)


# --------------------------------------------------------------------------- analyses


def comparison_metrics(
    t: FloatArray, data: FloatArray, controller: Controller, scenario: Scenario
) -> dict[str, float]:
    """The metrics of one saved run: :func:`stratoship.metrics.from_trajectory` and ``derived``.

    Parameters
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s (every controller sample).
    data : numpy.ndarray, shape (n_rows, len(CHANNELS))
        The run's channels.
    controller : Controller
        The law that produced the run (its gains enter the finite-time predictions).
    scenario : Scenario
        The scenario of the run (its tolerances).

    Returns
    -------
    dict of str to float
        The names of :data:`stratoship.engine.METRIC_NAMES` then those of
        :data:`stratoship.metrics.DERIVED_NAMES`.
    """
    base = from_trajectory(t, data, tolerances=scenario.tolerances)
    extra = derived(base, controller, tolerances=scenario.tolerances)
    out: dict[str, float] = dict(base)
    out.update({k: float(np.asarray(v)) for k, v in extra.items()})
    return out


def switching_rates(t: FloatArray, data: FloatArray) -> dict[str, float]:
    """How often the sliding variables switch sign once their surface is reached.

    Parameters
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s.
    data : numpy.ndarray, shape (n_rows, len(CHANNELS))
        The run's channels.

    Returns
    -------
    dict of str to float
        ``switch_rate_<axis>``: sign changes of ``s_<axis>`` per second from its first sign
        change to the end of the run (1/s; NaN if never reached). With ``sign(s)`` in the
        law each sign change switches the command ``a`` by twice the switching gain; the
        largest possible rate is one per sample (``1 / dt``).
    """
    out: dict[str, float] = {}
    for ax in _AXES:
        s = np.sign(_channel(data, f"s_{ax}"))
        flips = np.flatnonzero(s[1:] != s[:-1]) + 1
        if flips.size == 0 or not math.isfinite(float(t[-1] - t[flips[0]])):
            out[f"switch_rate_{ax}"] = math.nan
            continue
        span = float(t[-1] - t[flips[0]])
        out[f"switch_rate_{ax}"] = (flips.size - 1) / span if span > 0.0 else math.nan
    return out


def decay_rates(t: FloatArray, data: FloatArray) -> dict[str, float]:
    """Decay rates of the position errors over two decades: exponential or finite time.

    The local rate ``-d ln|e| / dt`` is constant (``alpha``) for the exponential decay of a
    linear surface, and grows as the error shrinks for a terminal surface: on
    ``e_dot = -(lambda e)^(q/p)`` the rate over a decade grows tenfold-smaller errors by
    ``10^(1 - q/p)``. The first times ``|e|`` falls to 100 m, 10 m and 1 m
    (:data:`DECADES`) give the two rates.

    Parameters
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s.
    data : numpy.ndarray, shape (n_rows, len(CHANNELS))
        The run's channels.

    Returns
    -------
    dict of str to float
        For ``x`` and ``y``: ``decay_rate_100_10_<ax>``, ``decay_rate_10_1_<ax>`` (1/s) and
        ``decay_ratio_<ax>`` (the second over the first); NaN where a level is never reached.
    """
    out: dict[str, float] = {}
    hi, mid, lo = DECADES
    for ax in ("x", "y"):
        e = np.abs(_channel(data, f"e_{ax}"))
        times = []
        for level in (hi, mid, lo):
            idx = np.flatnonzero(e <= level)
            times.append(float(t[idx[0]]) if idx.size else math.nan)
        t_hi, t_mid, t_lo = times
        r1 = math.log(hi / mid) / (t_mid - t_hi) if t_mid > t_hi else math.nan
        r2 = math.log(mid / lo) / (t_lo - t_mid) if t_lo > t_mid else math.nan
        out[f"decay_rate_100_10_{ax}"] = r1
        out[f"decay_rate_10_1_{ax}"] = r2
        out[f"decay_ratio_{ax}"] = r2 / r1 if math.isfinite(r1) and r1 > 0.0 else math.nan
    return out


def lyapunov_check(t: FloatArray, data: FloatArray) -> dict[str, float]:
    """Does ``V = s^T s / 2`` decrease until the surfaces are reached (Theorems 1-3)?

    Parameters
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s.
    data : numpy.ndarray, shape (n_rows, len(CHANNELS))
        The run's channels (``V`` and ``s_*``).

    Returns
    -------
    dict of str to float
        ``lyapunov_decrease``: fraction of the steps before the last surface is reached with
        ``V_(k+1) <= V_k`` (NaN if a surface is never reached or is reached at once);
        ``lyapunov_v0``: ``V`` at t = 0; ``lyapunov_vmax_after``: the largest ``V`` after
        all surfaces are reached, relative to ``V(0)``.
    """
    V = _channel(data, "V")
    reach = []
    for ax in _AXES:
        s = np.sign(_channel(data, f"s_{ax}"))
        hit = np.flatnonzero((s == 0.0) | (s != s[0]))
        reach.append(int(hit[0]) if hit.size else -1)
    v0 = float(V[0])
    if min(reach) < 0:
        return {"lyapunov_decrease": math.nan, "lyapunov_v0": v0, "lyapunov_vmax_after": math.nan}
    k_r = max(reach)
    dv = np.diff(V[: k_r + 1])
    frac = float(np.mean(dv <= 0.0)) if dv.size else math.nan
    after = float(np.max(V[k_r:]) / v0) if v0 > 0.0 else math.nan
    return {"lyapunov_decrease": frac, "lyapunov_v0": v0, "lyapunov_vmax_after": after}


def fls_approximation(
    t: FloatArray, data: FloatArray, *, smoothing: float = FLS_SMOOTHING
) -> dict[str, float]:
    """How well ``f_hat`` of the FLS follows the true lumped dynamics ``f = eta_ddot - a``.

    Parameters
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s (uniform).
    data : numpy.ndarray, shape (n_rows, len(CHANNELS))
        The run's channels (``f_*`` and ``f_hat_*``).
    smoothing : float
        Window of the centred moving average giving the slow part of ``f``, s.

    Returns
    -------
    dict of str to float
        Per axis (``x``, ``y``, ``psi``), over rows 1..n (row 0 precedes any adaptation):
        ``fls_rms_f_<ax>`` (RMS of f), ``fls_rms_err_<ax>`` (RMS of ``f_hat - f``),
        ``fls_nrmse_<ax>`` (their ratio), ``fls_corr_<ax>`` (Pearson correlation), and the
        same against the moving average of f with the prefix ``fls_slow_``; ``fls_rms_fhat_<ax>``
        (RMS of f_hat), ``fls_peak_f_<ax>`` and ``fls_peak_fhat_<ax>`` (max of |f| and
        |f_hat|). Units of f: m/s^2 (rad/s^2 on yaw); ratios and correlations are
        dimensionless.
    """
    dt = float(t[1] - t[0])
    width = max(1, round(smoothing / dt))
    kernel = np.ones(width) / width
    out: dict[str, float] = {}
    for ax in _AXES:
        f = _channel(data, f"f_{ax}")[1:]
        fh = _channel(data, f"f_hat_{ax}")[1:]
        slow = np.convolve(f, kernel, mode="same")
        for prefix, target in (("fls_", f), ("fls_slow_", slow)):
            rms_f = float(np.sqrt(np.mean(target**2)))
            rms_err = float(np.sqrt(np.mean((fh - target) ** 2)))
            corr = (
                float(np.corrcoef(fh, target)[0, 1])
                if np.std(fh) > 0.0 and np.std(target) > 0.0
                else math.nan
            )
            out[f"{prefix}rms_f_{ax}"] = rms_f
            out[f"{prefix}rms_err_{ax}"] = rms_err
            out[f"{prefix}nrmse_{ax}"] = rms_err / rms_f if rms_f > 0.0 else math.nan
            out[f"{prefix}corr_{ax}"] = corr
        out[f"fls_rms_fhat_{ax}"] = float(np.sqrt(np.mean(fh**2)))
        out[f"fls_peak_f_{ax}"] = float(np.max(np.abs(f)))
        out[f"fls_peak_fhat_{ax}"] = float(np.max(np.abs(fh)))
    return out


def _peak_a(data: FloatArray) -> dict[str, float]:
    return {f"peak_a_{ax}": float(np.max(np.abs(_channel(data, f"a_{ax}")))) for ax in _AXES}


def _analysis(t: FloatArray, data: FloatArray) -> dict[str, float]:
    out = switching_rates(t, data)
    out.update(decay_rates(t, data))
    out.update(lyapunov_check(t, data))
    out.update(_peak_a(data))
    return out


# --------------------------------------------------------------------------- tables


def _write_table(
    path_csv: Path,
    path_md: Path,
    rows: Sequence[str],
    values: Mapping[str, Mapping[str, float]],
    title: str,
    *,
    unit: Callable[[str], str] | None = None,
    describe: Callable[[str], str] | None = None,
) -> None:
    """Write a metric-by-law table as CSV (repr floats, exact) and Markdown.

    ``unit`` gives each row's unit (default :func:`_unit`); ``describe``, if given, adds a
    description column to the CSV.
    """
    unit_of = _unit if unit is None else unit
    with path_csv.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        head = _COMPARISON_HEAD if describe is not None else _COMPARISON_HEAD[:2]
        writer.writerow([*head, *LAWS])
        for name in rows:
            text = [describe(name)] if describe is not None else []
            writer.writerow(
                [name, unit_of(name), *text, *(repr(float(values[law][name])) for law in LAWS)]
            )
    lines = [
        f"# {title}",
        "",
        "| metric | unit | " + " | ".join(LAW_LABELS[law] for law in LAWS) + " |",
        "|---|---|" + "---:|" * len(LAWS),
    ]
    for name in rows:
        cells = " | ".join(_fmt(values[law][name]) for law in LAWS)
        lines.append(f"| `{name}` | {unit_of(name)} | {cells} |")
    path_md.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _read_table(path: Path) -> dict[str, dict[str, float]]:
    """Read a table written by :func:`_write_table`: ``{law: {metric: value}}``."""
    out: dict[str, dict[str, float]] = {law: {} for law in LAWS}
    with path.open(newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            for law in LAWS:
                out[law][row["metric"]] = float(row[law])
    return out


def robustness_summary(frame: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Summarise a Monte Carlo campaign, one column per law.

    Parameters
    ----------
    frame : pandas.DataFrame
        One row per run with the columns of :meth:`stratoship.result.BatchResult.to_dataframe`
        (``controller``, ``status`` and the metrics), several laws stacked.

    Returns
    -------
    dict of str to dict of str to float
        ``{law: {name: value}}`` with: ``runs``; ``completed`` (fraction that ran the whole
        horizon); ``success_rate`` (completed and settled within the horizon);
        ``settled_by_300s`` (settling time <= 300 s, the paper's figure horizon);
        ``settling_median``, ``settling_p95``, ``settling_max`` over the settled runs (s);
        medians of the chattering indices; median and max of the peak speed (m/s) and of
        the final position error (m); the median ratio ``ts_measured / ts_pred_tol`` per
        axis.
    """
    out: dict[str, dict[str, float]] = {}
    for law in LAWS:
        sub = frame[frame["controller"] == law]
        n = len(sub)
        ok = (sub["status"] == Status.OK.label).to_numpy()
        settle = sub["settling_time"].to_numpy(dtype=np.float64)
        settled = ok & np.isfinite(settle)
        st = settle[settled]
        row: dict[str, float] = {
            "runs": float(n),
            "completed": float(np.mean(ok)) if n else math.nan,
            "success_rate": float(np.mean(settled)) if n else math.nan,
            "settled_by_300s": float(np.mean(settled & (settle <= 300.0))) if n else math.nan,
            "settling_median": float(np.median(st)) if st.size else math.nan,
            "settling_p95": float(np.percentile(st, 95)) if st.size else math.nan,
            "settling_max": float(np.max(st)) if st.size else math.nan,
        }
        for name in (
            *(f"chatter_a_{ax}" for ax in _AXES),
            *(f"chatter_tau_{ax}" for ax in _BODY),
        ):
            row[f"{name}_median"] = float(np.nanmedian(sub[name].to_numpy(dtype=np.float64)))
        for name in ("peak_speed", "final_position_error"):
            values = sub[name].to_numpy(dtype=np.float64)
            row[f"{name}_median"] = float(np.nanmedian(values))
            row[f"{name}_max"] = float(np.nanmax(values))
        for ax in _AXES:
            measured = sub[f"ts_measured_{ax}"].to_numpy(dtype=np.float64)
            predicted = sub[f"ts_pred_tol_{ax}"].to_numpy(dtype=np.float64)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = measured / predicted
            ratio = ratio[np.isfinite(ratio)]
            row[f"ts_ratio_median_{ax}"] = float(np.median(ratio)) if ratio.size else math.nan
        out[law] = row
    return out


_ROBUSTNESS_ROWS: Final[tuple[str, ...]] = (
    "runs", "completed", "success_rate", "settled_by_300s",
    "settling_median", "settling_p95", "settling_max",
    "chatter_a_x_median", "chatter_a_y_median", "chatter_a_psi_median",
    "chatter_tau_u_median", "chatter_tau_v_median", "chatter_tau_r_median",
    "peak_speed_median", "peak_speed_max",
    "final_position_error_median", "final_position_error_max",
    "ts_ratio_median_x", "ts_ratio_median_y", "ts_ratio_median_psi",
)  # fmt: skip

_ROBUSTNESS_UNITS: Final[dict[str, str]] = {
    "runs": "-", "completed": "fraction", "success_rate": "fraction",
    "settled_by_300s": "fraction", "settling_median": "s", "settling_p95": "s",
    "settling_max": "s", "peak_speed_median": "m/s", "peak_speed_max": "m/s",
    "final_position_error_median": "m", "final_position_error_max": "m",
}  # fmt: skip


def _robustness_unit(name: str) -> str:
    if name in _ROBUSTNESS_UNITS:
        return _ROBUSTNESS_UNITS[name]
    if name.startswith("ts_ratio"):
        return "-"
    return _unit(name.removesuffix("_median"))


# --------------------------------------------------------------------------- claims


@dataclass(frozen=True, slots=True)
class Claim:
    """One claim of the paper, what was measured, and the verdict.

    Attributes
    ----------
    claim : str
        The claim, quoted or paraphrased, with its place in the paper.
    measured : str
        The numbers measured (Markdown).
    verdict : {"holds", "partly", "does not hold"}
    reason : str
        One line: why, with the rule applied.
    """

    claim: str
    measured: str
    verdict: Verdict
    reason: str


def _count_verdict(n_ok: int, n_all: int) -> Verdict:
    if n_all > 0 and n_ok == n_all:
        return "holds"
    return "partly" if n_ok > 0 else "does not hold"


def _in(value: float, band: tuple[float, float]) -> bool:
    return math.isfinite(value) and band[0] <= value <= band[1]


@dataclass(frozen=True, slots=True)
class _Evidence:
    """What the claims are judged on: the scenario and the tables read back from disk.

    Attributes
    ----------
    scenario : Scenario
        The study's scenario (its tolerances, gains and plant).
    cmp : mapping of str to mapping of str to float
        ``comparison.csv`` as ``{law: {metric: value}}`` (run 0 of the seed).
    rob : mapping of str to mapping of str to float
        ``robustness.csv`` as ``{law: {metric: value}}`` (the Monte Carlo summary).
    """

    scenario: Scenario
    cmp: Mapping[str, Mapping[str, float]]
    rob: Mapping[str, Mapping[str, float]]

    @property
    def smc(self) -> Mapping[str, float]:
        """Run 0 under SMC."""
        return self.cmp["smc"]

    @property
    def nts(self) -> Mapping[str, float]:
        """Run 0 under NTSMC."""
        return self.cmp["ntsmc"]

    @property
    def fls(self) -> Mapping[str, float]:
        """Run 0 under FLS-FTSMC."""
        return self.cmp["fls-ftsmc"]


def _reached(m: Mapping[str, float], tol_p: float, tol_y: float) -> bool:
    """Settled, and the final errors within the position and yaw tolerances."""
    return (
        math.isfinite(m["settling_time"])
        and m["final_position_error"] <= tol_p
        and abs(m["final_e_psi"]) <= tol_y
    )


def _claim_reaches_target(ev: _Evidence) -> Claim:
    """Claim 1: both SMC and FLS-FTSMC bring the airship to the target."""
    smc, nts, fls = ev.smc, ev.nts, ev.fls
    tol_p, tol_y = ev.scenario.tolerances.position, ev.scenario.tolerances.yaw
    ok = [_reached(m, tol_p, tol_y) for m in (smc, fls)]
    return Claim(
        "Both SMC and FLS-FTSMC are effective: the airship approaches the desired position "
        "(1800 m, 950 m, 0.86 rad) (Sec. 4.1-4.2, Fig. 4(a), 5(a), Remark 5)",
        "final position error SMC "
        f"{_fmt(smc['final_position_error'])} m, "
        f"FLS-FTSMC {_fmt(fls['final_position_error'])} m; "
        f"final yaw error SMC {_fmt(smc['final_e_psi'])} rad, FLS-FTSMC "
        f"{_fmt(fls['final_e_psi'])} rad; NTSMC {_fmt(nts['final_position_error'])} m",
        _count_verdict(sum(ok), 2),
        f"rule: settled and final errors within {_fmt(tol_p)} m and {_fmt(tol_y)} rad; "
        + ("both do" if all(ok) else "not both do"),
    )


def _claim_smc_asymptotic(ev: _Evidence) -> Claim:
    """Claim 2: SMC converges asymptotically (exponentially), settling in about 150 s."""
    smc, scenario = ev.smc, ev.scenario
    ratios = [smc[f"decay_ratio_{ax}"] for ax in ("x", "y")]
    expo = all(_in(r, EXPONENTIAL_RATIO) for r in ratios)
    in_band = _in(smc["settling_time"], SETTLING_BAND_SMC)
    return Claim(
        "SMC: the positioning errors converge to a small neighbourhood of zero "
        "asymptotically, settling in about 150 s (Sec. 4.1, Fig. 4(b))",
        f"settling time {_fmt_time(smc['settling_time'])}; decay rate of e_x "
        f"{_fmt(smc['decay_rate_100_10_x'])} then {_fmt(smc['decay_rate_10_1_x'])} 1/s "
        f"(ratio {_fmt(ratios[0])}), e_y ratio {_fmt(ratios[1])}; alpha = "
        f"{_fmt(_smc(scenario).alpha[0])} 1/s; ts_measured_x {_fmt_time(smc['ts_measured_x'])} "
        f"vs exponential prediction {_fmt_time(smc['ts_pred_tol_x'])}",
        "holds" if expo and in_band else ("partly" if expo or in_band else "does not hold"),
        f"rule: decay-rate ratio over the last two decades in {EXPONENTIAL_RATIO} "
        f"(exponential) and settling in {SETTLING_BAND_SMC} s; "
        + ("exponential decay at rate alpha" if expo else "decay not exponential")
        + (", settling in the band" if in_band else ", settling outside the band")
        + ". alpha is the project's choice (the paper gives none), picked for this time "
        "scale, so the 150 s is not independent evidence",
    )


def _claim_smc_chatters(ev: _Evidence) -> Claim:
    """Claim 3: the SMC inputs switch discontinuously and chatter visibly."""
    smc, scenario = ev.smc, ev.scenario
    rates = [smc[f"switch_rate_{ax}"] for ax in _AXES]
    n_ok = sum(math.isfinite(r) and r >= CHATTER_RATE for r in rates)
    dt = scenario.dt
    return Claim(
        "SMC: the control inputs switch discontinuously and the chattering is obvious "
        "(Sec. 4.1, Fig. 4(c))",
        "sign changes of s after reaching: "
        + ", ".join(f"{ax} {_fmt(r)}/s" for ax, r in zip(_AXES, rates, strict=True))
        + f" (at most {_fmt(1.0 / dt)}/s at dt = {_fmt(dt)} s); chattering index of a "
        + ", ".join(f"{_fmt(smc[f'chatter_a_{ax}'])}" for ax in _AXES)
        + " (m/s^3, m/s^3, rad/s^3)",
        _count_verdict(n_ok, 3),
        f"rule: s switches at least {_fmt(CHATTER_RATE)} times per second on every axis "
        "once reached; with sign(s) every switch jumps a by 2 gamma = "
        f"{_fmt(2 * _smc(scenario).gamma[0])}",
    )


def _claim_fls_finite_time(ev: _Evidence) -> Claim:
    """Claim 4: the FLS-FTSMC errors reach zero in finite time, in about 50-100 s."""
    fls, scenario = ev.fls, ev.scenario
    ratios_f = [fls[f"decay_ratio_{ax}"] for ax in ("x", "y")]
    finite = all(math.isfinite(r) and r >= FINITE_TIME_RATIO for r in ratios_f)
    band = _in(fls["settling_time"], SETTLING_BAND_FLS)
    return Claim(
        "FLS-FTSMC: the positioning errors converge to zero in finite time (Sec. 4.2, "
        "Fig. 5(b), where they vanish in about 50-100 s)",
        f"settling time {_fmt_time(fls['settling_time'])}; zero-error times x "
        f"{_fmt_time(fls['zero_time_x'])}, y {_fmt_time(fls['zero_time_y'])}, psi "
        f"{_fmt_time(fls['zero_time_psi'])}; decay-rate ratio e_x {_fmt(ratios_f[0])}, "
        f"e_y {_fmt(ratios_f[1])} "
        f"(theory 10^(1-q/p) = {_fmt(10 ** (1 - _q_over_p(scenario)))})",
        "holds" if finite and band else ("partly" if finite or band else "does not hold"),
        f"rule: decay accelerating (ratio >= {_fmt(FINITE_TIME_RATIO)}, the finite-time "
        f"signature) and settling in {SETTLING_BAND_FLS} s; "
        + ("finite-time decay" if finite else "no finite-time signature")
        + (", settling in the band" if band else ", settling outside the 50-100 s band"),
    )


def _claim_less_chattering(ev: _Evidence) -> Claim:
    """Claim 5: FLS-FTSMC chatters less than SMC."""
    smc, fls, rob, scenario = ev.smc, ev.fls, ev.rob, ev.scenario
    pairs_a = [(fls[f"chatter_a_{ax}"], smc[f"chatter_a_{ax}"]) for ax in _AXES]
    pairs_tau = [(fls[f"chatter_tau_{ax}"], smc[f"chatter_tau_{ax}"]) for ax in _BODY]
    lower_a = [f < s for f, s in pairs_a]
    lower_tau = [f < s for f, s in pairs_tau]
    ratio_text_a = ", ".join(
        f"{ax} {_fmt(f / s)}" for ax, (f, s) in zip(_AXES, pairs_a, strict=True)
    )
    ratio_text_tau = ", ".join(
        f"{ax} {_fmt(f / s)}" for ax, (f, s) in zip(_BODY, pairs_tau, strict=True)
    )
    n_lower = sum(lower_a) + sum(lower_tau)
    return Claim(
        "FLS-FTSMC decreases chattering effectively compared to SMC (Abstract; Sec. 4.2, "
        "Fig. 5(c) vs 4(c))",
        f"chattering index FLS-FTSMC / SMC, command a: {ratio_text_a}; force tau: "
        f"{ratio_text_tau}; Monte Carlo medians of tau_u: FLS-FTSMC "
        f"{_fmt(rob['fls-ftsmc']['chatter_tau_u_median'])}, SMC "
        f"{_fmt(rob['smc']['chatter_tau_u_median'])} N/s",
        _count_verdict(n_lower, 6),
        f"rule: lower index on all 6 signals; lower on {sum(lower_a)}/3 of a and "
        f"{sum(lower_tau)}/3 of tau. Both laws keep sign(); the switching gain drops from "
        f"gamma = {_fmt(_smc(scenario).gamma[0])} "
        f"to kappa = {_fmt(_fls(scenario).ntsm.kappa[0])}",
    )


def _claim_faster(ev: _Evidence) -> Claim:
    """Claim 6: FLS-FTSMC converges faster than SMC (run 0 and the Monte Carlo median)."""
    smc, nts, fls, rob = ev.smc, ev.nts, ev.fls, ev.rob
    faster = fls["settling_time"] < smc["settling_time"]
    faster_mc = rob["fls-ftsmc"]["settling_median"] < rob["smc"]["settling_median"]
    return Claim(
        "FLS-FTSMC ensures faster convergence compared to SMC (Abstract; Sec. 4.2)",
        f"settling FLS-FTSMC {_fmt_time(fls['settling_time'])} vs SMC "
        f"{_fmt_time(smc['settling_time'])} (NTSMC {_fmt_time(nts['settling_time'])}); "
        f"Monte Carlo medians {_fmt_time(rob['fls-ftsmc']['settling_median'])} vs "
        f"{_fmt_time(rob['smc']['settling_median'])}",
        "holds" if faster and faster_mc else ("partly" if faster or faster_mc else "does not hold"),
        "rule: shorter settling time on run 0 and in the Monte Carlo median; "
        + ("both shorter" if faster and faster_mc else "not both shorter"),
    )


def _claim_formula28(ev: _Evidence) -> Claim:
    """Claim 7: on the surface the error vanishes in the finite time of formula (28)."""
    parts = []
    n28 = 0
    n28_all = 0
    for law, m in (("ntsmc", ev.nts), ("fls-ftsmc", ev.fls)):
        for ax in _AXES:
            meas, pred, pred28 = (
                m[f"ts_measured_{ax}"],
                m[f"ts_pred_tol_{ax}"],
                m[f"ts_pred28_{ax}"],
            )
            if not (math.isfinite(meas) and math.isfinite(pred) and pred > 0.0):
                continue
            n28_all += 1
            n28 += _in(meas / pred, FORMULA28_BAND)
            parts.append(
                f"{LAW_LABELS[law]} {ax}: {_fmt(meas)} vs {_fmt(pred)} s "
                f"((28) to zero {_fmt(pred28)} s)"
            )
    return Claim(
        "On the surface s = 0 the error reaches zero in the finite time t_s of (28) "
        "(Sec. 3.2, Theorem 2, Remarks 3-4)",
        "measured time on the surface to the tolerance vs (28) integrated to the tolerance: "
        + "; ".join(parts),
        _count_verdict(n28, n28_all),
        f"rule: measured / predicted in {FORMULA28_BAND} on every axis; "
        f"{n28}/{n28_all} axes agree. Measured from the first sign change of s, which the "
        "sampled sign() law crosses and then chatters about",
    )


def _claim_fls_approximates(ev: _Evidence) -> Claim:
    """Claim 8: the FLS approximates the uncertain dynamics online."""
    fls = ev.fls
    n_fls = sum(
        fls[f"fls_corr_{ax}"] >= FLS_MIN_CORRELATION and fls[f"fls_nrmse_{ax}"] <= FLS_MAX_NRMSE
        for ax in _AXES
    )
    return Claim(
        "The FLS approximates the uncertain dynamics of the airship online (Abstract; Sec. 3.3, 5)",
        "f_hat vs true f over the run, correlation / RMS error relative to RMS f: "
        + "; ".join(
            f"{ax} {_fmt(fls[f'fls_corr_{ax}'])} / {_fmt(fls[f'fls_nrmse_{ax}'])}" for ax in _AXES
        )
        + "; RMS f_hat / RMS f: "
        + "; ".join(
            f"{ax} {_fmt(fls[f'fls_rms_fhat_{ax}'])} / {_fmt(fls[f'fls_rms_f_{ax}'])}"
            for ax in _AXES
        )
        + "; peak |f_hat| / peak |f|: "
        + "; ".join(
            f"{ax} {_fmt(fls[f'fls_peak_fhat_{ax}'])} / {_fmt(fls[f'fls_peak_f_{ax}'])}"
            for ax in _AXES
        )
        + f"; against the {_fmt(FLS_SMOOTHING)} s moving average of f: "
        + "; ".join(
            f"{ax} {_fmt(fls[f'fls_slow_corr_{ax}'])} / {_fmt(fls[f'fls_slow_nrmse_{ax}'])}"
            for ax in _AXES
        ),
        _count_verdict(n_fls, 3),
        f"rule: correlation >= {_fmt(FLS_MIN_CORRELATION)} and relative RMS error <= "
        f"{_fmt(FLS_MAX_NRMSE)} on every axis (raw f); {n_fls}/3 axes pass. The adaptive "
        "law (33) is driven by s, not by f - f_hat, and s is of the order of the position "
        "error (km) while the surface is being reached",
    )


def _claim_robust(ev: _Evidence) -> Claim:
    """Claim 9: the laws are effective under the scenario's parameter uncertainty."""
    rob = ev.rob
    n_runs = int(rob["fls-ftsmc"]["runs"])
    rates_mc = {law: rob[law]["success_rate"] for law in LAWS}
    worst = min(rates_mc["smc"], rates_mc["fls-ftsmc"])
    verdict: Verdict = (
        "holds"
        if worst >= ROBUST_RATE[0]
        else ("partly" if worst >= ROBUST_RATE[1] else "does not hold")
    )
    return Claim(
        f"The laws are effective with every parameter uncertain by "
        f"{_fmt(100 * ev.scenario.uncertainty)} % (Sec. 4; the paper shows one draw)",
        f"{n_runs} perturbed airships per law, success rate (completed and settled): "
        + ", ".join(f"{LAW_LABELS[law]} {_fmt(rates_mc[law])}" for law in LAWS)
        + "; settling median / p95: "
        + ", ".join(
            f"{LAW_LABELS[law]} {_fmt(rob[law]['settling_median'])} / "
            f"{_fmt(rob[law]['settling_p95'])} s"
            for law in LAWS
        ),
        verdict,
        f"rule: success rate >= {_fmt(ROBUST_RATE[0])} for SMC and FLS-FTSMC holds, >= "
        f"{_fmt(ROBUST_RATE[1])} partly",
    )


def _claim_lyapunov(ev: _Evidence) -> Claim:
    """Claim 10: every surface is reached and V = s^T s / 2 decreases until then."""
    laws = (ev.smc, ev.nts, ev.fls)
    reached_all = all(math.isfinite(m["reach_time"]) for m in laws)
    decr = [m["lyapunov_decrease"] for m in laws]
    n_dec = sum(math.isfinite(d) and d >= 0.99 for d in decr)
    return Claim(
        "The sliding variables reach zero and the closed loop is stable, by the Lyapunov "
        "function V = s^T s / 2 (Theorems 1-3, Remark 5: finite-time convergence of both "
        "the errors and the sliding manifold)",
        "all surfaces reached at "
        + ", ".join(f"{LAW_LABELS[law]} {_fmt_time(ev.cmp[law]['reach_time'])}" for law in LAWS)
        + "; fraction of steps with V non-increasing before that: "
        + ", ".join(f"{LAW_LABELS[law]} {_fmt(d)}" for law, d in zip(LAWS, decr, strict=True)),
        "holds" if reached_all and n_dec == 3 else ("partly" if reached_all else "does not hold"),
        "rule: every surface reached and V non-increasing on >= 99 % of the steps before",
    )


def _claim_ntsmc_nonsingular(ev: _Evidence) -> Claim:
    """Claim 11: the NTSMC command stays bounded (no singularity) and settles."""
    nts = ev.nts
    nts_ok = all(math.isfinite(nts[f"peak_a_{ax}"]) for ax in _AXES) and math.isfinite(
        nts["settling_time"]
    )
    return Claim(
        "The NTSMC avoids the singularity of terminal sliding mode control and overcomes "
        "the asymptotic convergence of SMC (Abstract; Sec. 3.2)",
        "NTSMC peak |a| "
        + ", ".join(f"{ax} {_fmt(nts[f'peak_a_{ax}'])}" for ax in _AXES)
        + f"; settling {_fmt_time(nts['settling_time'])}; decay-rate ratio e_x "
        f"{_fmt(nts['decay_ratio_x'])}, e_y {_fmt(nts['decay_ratio_y'])}",
        "holds" if nts_ok else "does not hold",
        "rule: bounded command (no e_dot^(-k) term: 2 - p/q > 0) and settled; the decay "
        "ratio shows whether its convergence is finite-time",
    )


def _claim_physical(ev: _Evidence) -> Claim:
    """Claim 12 (implicit, not the paper's): the manoeuvre is physically plausible."""
    cmp = ev.cmp
    laws = (ev.smc, ev.nts, ev.fls)
    peak_speed = max(m["peak_speed"] for m in laws)
    peak_force = max(max(m["peak_tau_u"], m["peak_tau_v"]) for m in laws)
    params = ev.scenario.params
    k_z = math.sqrt(params.I_z / params.m)
    b = (params.K / (4.0 / 3.0 * math.pi * HULL_FINENESS)) ** (1.0 / 3.0)
    length = 2.0 * HULL_FINENESS * b
    plausible = peak_speed <= REAL_SPEED[1] and peak_force <= REAL_THRUST[1]
    return Claim(
        "Implicit: the simulated manoeuvre is physically meaningful for a stratospheric "
        "airship (real ones fly at 10-25 m/s with 1-2 kN of thrust)",
        "peak speed "
        + ", ".join(f"{LAW_LABELS[law]} {_fmt(cmp[law]['peak_speed'])}" for law in LAWS)
        + " m/s; peak |tau_u|, |tau_v| "
        + ", ".join(
            f"{LAW_LABELS[law]} {_fmt(cmp[law]['peak_tau_u'] / 1e3)}, "
            f"{_fmt(cmp[law]['peak_tau_v'] / 1e3)} kN"
            for law in LAWS
        )
        + "; peak |tau_r| "
        + ", ".join(f"{LAW_LABELS[law]} {_fmt(cmp[law]['peak_tau_r'])}" for law in LAWS)
        + f" N m; yaw inertia I_z = {_fmt(params.I_z)} kg m^2 gives a radius of gyration "
        f"sqrt(I_z / m) = {_fmt(k_z)} m on a hull of about {_fmt(length)} m",
        "holds" if plausible else "does not hold",
        f"rule: peak speed <= {_fmt(REAL_SPEED[1])} m/s and peak force <= "
        f"{_fmt(REAL_THRUST[1] / 1e3)} kN; the paper's gains without limits "
        + ("stay within them" if plausible else "exceed both by far"),
    )


#: The claims of the report, in its order: each judges one claim from the tables.
_CLAIM_RULES: Final[tuple[Callable[[_Evidence], Claim], ...]] = (
    _claim_reaches_target,
    _claim_smc_asymptotic,
    _claim_smc_chatters,
    _claim_fls_finite_time,
    _claim_less_chattering,
    _claim_faster,
    _claim_formula28,
    _claim_fls_approximates,
    _claim_robust,
    _claim_lyapunov,
    _claim_ntsmc_nonsingular,
    _claim_physical,
)


def _claims(
    scenario: Scenario,
    cmp: Mapping[str, Mapping[str, float]],
    rob: Mapping[str, Mapping[str, float]],
) -> list[Claim]:
    """Evaluate every claim of :data:`_CLAIM_RULES` from the tables read back from disk."""
    evidence = _Evidence(scenario, cmp, rob)
    return [rule(evidence) for rule in _CLAIM_RULES]


def _smc(scenario: Scenario) -> SMC:
    law = scenario.law("smc")
    assert isinstance(law, SMC)
    return law


def _ntsmc(scenario: Scenario) -> NTSMC:
    law = scenario.law("ntsmc")
    assert isinstance(law, NTSMC)
    return law


def _fls(scenario: Scenario) -> FLSFTSMC:
    law = scenario.law("fls-ftsmc")
    assert isinstance(law, FLSFTSMC)
    return law


def _q_over_p(scenario: Scenario) -> float:
    ntsm = _fls(scenario).ntsm
    return ntsm.q / ntsm.p


# --------------------------------------------------------------------------- report


def _versions() -> str:
    import matplotlib
    import numba
    import pandas

    import stratoship

    return (
        f"stratoship {stratoship.__version__}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, numba {numba.__version__}, pandas {pandas.__version__}, "
        f"matplotlib {matplotlib.__version__}"
    )


def _vec(values: Sequence[float]) -> str:
    return "diag(" + ", ".join(_fmt(v) for v in values) + ")"


def _decisions(scenario: Scenario) -> list[str]:
    """The choices in force, read from the scenario and its laws."""
    smc, nts, fls = _smc(scenario), _ntsmc(scenario), _fls(scenario)
    p = scenario.params
    approx = fls.fls
    aero = scenario.aero.pack()
    sign_text = (
        "sign(s) (no boundary layer), as the paper"
        if not any(smc.boundary_layer + nts.boundary_layer + fls.ntsm.boundary_layer)
        else "boundary layers "
        f"SMC {_vec(smc.boundary_layer)}, NTSMC {_vec(nts.boundary_layer)}, "
        f"FLS-FTSMC {_vec(fls.ntsm.boundary_layer)}"
    )
    return [
        f"Plant preset `{scenario.plant_preset}`: m = {_fmt(p.m)} kg, m_u = {_fmt(p.m_u)} kg, "
        f"m_v = {_fmt(p.m_v)} kg, I_z = {_fmt(p.I_z)} kg m^2, I_r = {_fmt(p.I_r)} kg m^2, "
        f"x_G = {_fmt(p.x_G)} m, y_G = {_fmt(p.y_G)} m, K = {_fmt(p.K)} m^3; every parameter "
        f"times 1 + U(-{_fmt(scenario.uncertainty)}, +{_fmt(scenario.uncertainty)}), "
        "independently; run i draws from child i of SeedSequence(seed); the controllers keep "
        "the nominal values.",
        f"Air density {_fmt(scenario.rho)} kg/m^3 at {scenario.altitude:.0f} m (US 1976); "
        f"aerodynamics `{scenario.aero.name}` (packed coefficients "
        f"{[_fmt(float(c)) for c in aero.coefficients]}: -C_D0, C_Y_fin, C_Y_cross, C_n_fin); "
        "Munk moment (m_v - m_u) u_r v_r in the added-mass term.",
        "Every law outputs an earth-frame acceleration command a (the paper's 'tau'); the "
        "force is tau = M_hat J^T (a - J_dot nu) + N_hat(nu) for SMC and NTSMC, and "
        "tau = M_bar J^T (a - J_dot nu) for FLS-FTSMC with M_bar = "
        + ("the nominal inertia M_hat." if fls.inertia == "nominal" else "I (paper-literal).")
        + " No actuator limits (tau_max = "
        f"{[_fmt(v) for v in scenario.limits.tau_max]}).",
        f"SMC: alpha = {_vec(smc.alpha)} 1/s (chosen: the paper gives none), rho = "
        f"{_vec(smc.rho)}, gamma = {_vec(smc.gamma)} (paper).",
        f"NTSMC and FLS-FTSMC: lambda = {_vec(nts.lam)} / {_vec(fls.ntsm.lam)}, kappa = "
        f"{_vec(nts.kappa)} / {_vec(fls.ntsm.kappa)}, p = {nts.p}, q = {nts.q} (paper).",
        f"FLS: {approx.n_rules} rules on x = [e, e_dot, eta, eta_dot, eta_ddot] (15 inputs) "
        f"divided by the scales {[_fmt(v) for v in approx.input_scale]}; centres a scrambled "
        f"Halton set in [-1, 1]^15 (seed {approx.seed}); Gaussian widths {_fmt(approx.width)} "
        "(normalised units); basis as the softmax of the summed negative squared distances; "
        "Theta(0) = 0; adaptive law (33) once per sample, semi-implicit in the leakage "
        "(Theta_(k+1) = (Theta_k + dt Gamma_W xi s^T) / (1 + dt gamma_W beta_W ||s||)), "
        f"Gamma_W = "
        f"{_fmt(approx.gamma_W)} I and beta_W = {_fmt(approx.beta_W)}; eta_ddot by backward "
        "difference of the measured eta_dot (0 at t = 0).",
        f"Switching: {sign_text}. Yaw error wrapped to (-pi, pi].",
        f"Disturbance: {len(scenario.disturbance.terms)} term(s), scale "
        f"{_fmt(scenario.disturbance.scale)}: "
        + "; ".join(
            f"{_fmt(term.amplitude)} cos({_fmt(term.omega)} t + {_fmt(term.phase)}) on {term.axis}"
            for term in scenario.disturbance.terms
        )
        + " (the paper's 0.2 cos(pi t / 100) N, literal).",
        f"eta0 = {list(scenario.eta0)}, nu0 = {list(scenario.nu0)}, eta_d = "
        f"{list(scenario.eta_d)} (950 m, not the 800 m of the SMC paragraph, a typo); horizon "
        f"{_fmt(scenario.duration)} s; controller and RK4 step dt = {_fmt(scenario.dt)} s "
        f"({scenario.substeps} RK4 step(s) per sample), zero-order hold.",
        f"Settling tolerances: {_fmt(scenario.tolerances.position)} m on hypot(e_x, e_y), "
        f"{_fmt(scenario.tolerances.yaw)} rad on |e_psi|.",
    ]


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def clean(cell: str) -> str:
        return cell.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(clean(c) for c in row) + " |" for row in rows]
    return lines


def _report_text(
    scenario: Scenario,
    *,
    seed: int,
    runs: int,
    cmp: Mapping[str, Mapping[str, float]],
    rob: Mapping[str, Mapping[str, float]],
    consistency: float,
    comparison_md: str,
    robustness_md: str,
    sensitivity_md: str,
    figures: Sequence[str],
    img_prefix: str = "",
) -> str:
    """The Markdown of ``report.md``."""
    claims = _claims(scenario, cmp, rob)
    lines = [
        "# Reproduction of Yang (2019), Section 4",
        "",
        "Y. Yang, *Finite time positioning control for a stratospheric airship*, Advances in "
        "Space Research, 2019, doi 10.1016/j.asr.2018.12.038.",
        "",
        f"- Scenario: `{scenario.name}`: {scenario.description}",
        f"- Seed: {seed} (run 0 of SeedSequence({seed}): the same perturbed airship for the "
        f"three laws); Monte Carlo: {runs} perturbed airships per law, runs 0..{runs - 1} of "
        "the same seed.",
        f"- Software: {_versions()}.",
        "- Every number below is computed from the files of this directory: the trajectories "
        "read back from `trajectory_<law>.csv` (metrics recomputed by "
        "`stratoship.metrics.from_trajectory`), the Monte Carlo from `robustness_runs.csv`. "
        f"Largest relative difference between these and the engine's online metrics: "
        f"{consistency:.2e}.",
        "",
        "## Decisions in force",
        "",
        *(f"- {d}" for d in _decisions(scenario)),
        "",
        "## Claims",
        "",
        "Verdicts follow fixed rules, stated in each row; nothing was tuned to make a claim hold.",
        "",
        *_md_table(
            ("#", "claim (paper)", "measured", "verdict", "reason"),
            [
                (str(i), c.claim, c.measured, f"**{c.verdict}**", c.reason)
                for i, c in enumerate(claims, start=1)
            ],
        ),
        "",
        "## Summary",
        "",
        "- Holds: "
        + (", ".join(str(i) for i, c in enumerate(claims, 1) if c.verdict == "holds") or "none"),
        "- Partly: "
        + (", ".join(str(i) for i, c in enumerate(claims, 1) if c.verdict == "partly") or "none"),
        "- Does not hold: "
        + (
            ", ".join(str(i) for i, c in enumerate(claims, 1) if c.verdict == "does not hold")
            or "none"
        ),
        "",
        "## Run 0: the three laws on the same airship",
        "",
        *comparison_md.splitlines()[2:],
        "",
        "## Monte Carlo robustness",
        "",
        *robustness_md.splitlines()[2:],
        "",
        "## Sensitivity of run 0 to the values the paper does not give",
        "",
        "One value changed at a time (`baseline` = the scenario's value, used by every verdict "
        "above); documentation of the choices, not a search for better numbers.",
        "",
        *sensitivity_md.splitlines()[2:],
        "",
        "## Figures",
        "",
        *(f"![{name}]({img_prefix}{name})" for name in figures),
        "",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------- figures


def _figures(results: Mapping[str, SimulationResult], scenario: Scenario, out: Path) -> list[Path]:
    """Draw and save the figures of the study."""
    from stratoship import plots

    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("fig4.png", lambda: plots.plot_run(results["smc"], title="SMC (paper Fig. 4)")),
        ("fig4_acceleration.png", lambda: plots.plot_acceleration(results["smc"])),
        (
            "fig5.png",
            lambda: plots.plot_run(results["fls-ftsmc"], title="FLS-FTSMC (paper Fig. 5)"),
        ),
        ("fig5_acceleration.png", lambda: plots.plot_acceleration(results["fls-ftsmc"])),
        ("fig_ntsmc.png", lambda: plots.plot_run(results["ntsmc"], title="NTSMC")),
        (
            "comparison.png",
            lambda: plots.plot_comparison(
                [results[law] for law in LAWS],
                tolerances=scenario.tolerances,
                title="SMC, NTSMC and FLS-FTSMC on the same perturbed airship",
            ),
        ),
    ]
    paths = []
    for name, make in jobs:
        path = out / name
        plots.save_figure(make(), path)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- sensitivity

#: Multipliers of the scenario's value tried one at a time by :func:`sensitivity`.
SENSITIVITY_FACTORS: Final[dict[str, tuple[float, ...]]] = {
    "alpha": (0.4, 1.0, 2.0, 4.0),
    "n_rules": (0.5, 1.0, 2.0, 4.0),
    "width": (0.5, 1.0, 2.0),
    "gamma_W": (1e-6, 0.25, 1.0, 4.0),  # 1e-6: the adaptation practically off, f_hat ~ 0
    "beta_W": (0.1, 1.0, 10.0),
}

#: Columns of the sensitivity table after ``law``, ``parameter``, ``value``, ``baseline``.
SENSITIVITY_METRICS: Final[tuple[str, ...]] = (
    "settling_time", "reach_time", "peak_speed", "peak_tau_u",
    "chatter_a_x", "chatter_tau_u",
    "fls_corr_x", "fls_corr_y", "fls_corr_psi",
    "fls_nrmse_x", "fls_nrmse_y", "fls_nrmse_psi",
)  # fmt: skip


def _fls_variant(
    law: FLSFTSMC,
    *,
    changes: Mapping[str, float] | None = None,
    inertia: Literal["nominal", "identity"] | None = None,
) -> FLSFTSMC:
    """A copy of a FLS-FTSMC with some approximator settings or the inertia changed."""
    fls = law.fls
    new = dict(changes or {})
    approx = FuzzyApproximator(
        n_rules=int(new.get("n_rules", fls.n_rules)),
        width=float(new.get("width", fls.width)),
        input_scale=fls.input_scale,
        gamma_W=float(new.get("gamma_W", fls.gamma_W)),
        beta_W=float(new.get("beta_W", fls.beta_W)),
        seed=fls.seed,
    )
    ntsm = law.ntsm
    return FLSFTSMC(
        lam=ntsm.lam, kappa=ntsm.kappa, p=ntsm.p, q=ntsm.q, boundary_layer=ntsm.boundary_layer,
        fls=approx, inertia=law.inertia if inertia is None else inertia,
    )  # fmt: skip


def sensitivity(scenario: Scenario, *, seed: int = 0) -> list[dict[str, float | str]]:
    """One-at-a-time sensitivity of run 0 to the values the paper does not give.

    This documents the choices; it changes nothing in the study, whose verdicts use the
    scenario's values. Each parameter of :data:`SENSITIVITY_FACTORS` is multiplied by each
    factor in turn, the others kept: SMC's ``alpha`` (all three axes), and the FLS rule
    count, width, adaptation gain ``gamma_W`` and leakage ``beta_W``; one more FLS-FTSMC
    run uses the paper-literal ``M_bar = I``.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its laws are the baseline).
    seed : int
        Root seed; run 0 is simulated (the airship of :func:`reproduce`).

    Returns
    -------
    list of dict
        One row per run: ``law``, ``parameter``, ``value`` (as text), ``baseline``
        (``"yes"`` for the scenario's value) and :data:`SENSITIVITY_METRICS` (FLS columns NaN
        for SMC).
    """
    smc, fls = _smc(scenario), _fls(scenario)
    runs: list[tuple[str, str, str, bool, Controller]] = []
    for factor in SENSITIVITY_FACTORS["alpha"]:
        alpha = tuple(a * factor for a in smc.alpha)
        law_smc = SMC(alpha=alpha, rho=smc.rho, gamma=smc.gamma, boundary_layer=smc.boundary_layer)
        runs.append(("smc", "alpha", _vec(alpha), factor == 1.0, law_smc))
    base = {
        "n_rules": fls.fls.n_rules,
        "width": fls.fls.width,
        "gamma_W": fls.fls.gamma_W,
        "beta_W": fls.fls.beta_W,
    }
    for i, (name, value0) in enumerate(base.items()):
        for factor in SENSITIVITY_FACTORS[name]:
            if factor == 1.0 and i > 0:
                continue  # the baseline FLS-FTSMC run appears once
            value: float | int = (
                max(1, round(value0 * factor)) if name == "n_rules" else (value0 * factor)
            )
            variant = _fls_variant(fls, changes={name: float(value)})
            runs.append(("fls-ftsmc", name, _fmt(float(value)), factor == 1.0, variant))
    literal = _fls_variant(fls, inertia="identity")
    runs.append(
        ("fls-ftsmc", "inertia", "identity (M_bar = I)", fls.inertia == "identity", literal)
    )
    rows: list[dict[str, float | str]] = []
    for law_name, parameter, value_text, is_base, law in runs:
        # every sample: the switching and decay rates read the whole trajectory
        result = simulate(scenario, controller=law, runs=1, seed=seed,
                          save=Trajectories(every=1))[0]  # fmt: skip
        metrics = comparison_metrics(result.t, result.data, law, scenario)
        if law_name == "fls-ftsmc":
            metrics.update(fls_approximation(result.t, result.data))
        row: dict[str, float | str] = {
            "law": law_name,
            "parameter": parameter,
            "value": value_text,
            "baseline": "yes" if is_base else "no",
            "status": result.status.label,
        }
        row.update({k: float(metrics.get(k, math.nan)) for k in SENSITIVITY_METRICS})
        rows.append(row)
    return rows


def _write_sensitivity(
    path_csv: Path, path_md: Path, rows: Sequence[Mapping[str, float | str]], title: str
) -> None:
    head = ["law", "parameter", "value", "baseline", "status", *SENSITIVITY_METRICS]
    with path_csv.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(head)
        for row in rows:
            writer.writerow(
                [row[k] if isinstance(row[k], str) else repr(float(row[k])) for k in head]
            )
    units = [_unit(k) for k in SENSITIVITY_METRICS]
    lines = [
        f"# {title}",
        "",
        "| law | parameter | value | baseline | status | "
        + " | ".join(f"`{k}` ({u})" for k, u in zip(SENSITIVITY_METRICS, units, strict=True))
        + " |",
        "|---|---|---|---|---|" + "---:|" * len(SENSITIVITY_METRICS),
    ]
    for row in rows:
        cells = [str(row[k]) for k in ("law", "parameter", "value", "baseline", "status")]
        cells += [_fmt(float(row[k])) for k in SENSITIVITY_METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    path_md.write_text("\n".join(lines) + "\n", encoding="utf-8")


# --------------------------------------------------------------------------- every registered law

#: Rows of ``all_laws.*`` measured on run 0 of the seed, after ``status``.
ALL_LAWS_RUN0: Final[tuple[str, ...]] = (
    "settling_time", "final_position_error", "final_e_psi", "peak_speed",
    "peak_tau_u", "peak_tau_v", "peak_tau_r", "effort_force", "chatter_tau_uv", "reach_time",
)  # fmt: skip

_ALL_LAWS_TEXT: Final[dict[str, tuple[str, str]]] = {
    "status": ("-", "how run 0 ended (ok: it flew the whole horizon)"),
    "final_e_psi": ("rad", "yaw error at the end of the horizon"),
    "runs": ("-", "Monte Carlo: perturbed airships per law (the same ones for every law)"),
    "completed": ("fraction", "Monte Carlo: fraction that ran the whole horizon"),
    "success_rate": ("fraction", "Monte Carlo: fraction completed and settled in the horizon"),
    "settled_fraction": (
        "fraction",
        f"Monte Carlo: fraction completed with final position error < {SETTLED_POSITION:g} m "
        f"and final |e_psi| < {SETTLED_YAW:g} rad",
    ),
    "settling_median": ("s", "Monte Carlo: median settling time of the successful runs"),
    "settling_p95": ("s", "Monte Carlo: 95th percentile of the successful runs' settling time"),
    "peak_speed_median": ("m/s", "Monte Carlo: median of the peak speed"),
}


def _all_laws_unit(name: str) -> str:
    return _ALL_LAWS_TEXT[name][0] if name in _ALL_LAWS_TEXT else _unit(name)


def _all_laws_description(name: str) -> str:
    return _ALL_LAWS_TEXT[name][1] if name in _ALL_LAWS_TEXT else _describe(name)


def _all_laws_cell(value: float | str) -> str:
    return value if isinstance(value, str) else _fmt(value)


def _write_all_laws(
    path_csv: Path,
    path_md: Path,
    values: Mapping[str, Mapping[str, float | str]],
    *,
    seed: int,
    runs: int,
    scenario_name: str,
) -> None:
    """Write the all-laws table: CSV (repr floats, exact; law names) and Markdown (labels).

    The CSV has the columns ``metric``, ``unit``, ``description`` and one per law (its
    registry name); the Markdown two tables, run 0 and the Monte Carlo, one column per law
    (its ``label()``).
    """
    laws = list(values)
    rows = ["status", *ALL_LAWS_RUN0, *MONTE_CARLO_NAMES]
    with path_csv.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow([*_COMPARISON_HEAD, *laws])
        for name in rows:
            cells = [
                v if isinstance(v, str) else repr(float(v))
                for v in (values[law][name] for law in laws)
            ]
            writer.writerow([name, _all_laws_unit(name), _all_laws_description(name), *cells])
    head = [
        "| metric | unit | " + " | ".join(law_label(law) for law in laws) + " |",
        "|---|---|" + "---:|" * len(laws),
    ]

    def table(names: Sequence[str]) -> list[str]:
        return head + [
            f"| `{name}` | {_all_laws_unit(name)} | "
            + " | ".join(_all_laws_cell(values[law][name]) for law in laws)
            + " |"
            for name in names
        ]

    lines = [
        f"# Every registered law on the {scenario_name} manoeuvre, seed {seed}",
        "",
        f"Run 0 of seed {seed} (the same perturbed airship for every law):",
        "",
        *table(["status", *ALL_LAWS_RUN0]),
        "",
        f"Monte Carlo: runs 0..{runs - 1} of seed {seed}, the same {runs} perturbed airships "
        "for every law:",
        "",
        *table(MONTE_CARLO_NAMES),
    ]
    path_md.write_text("\n".join(lines) + "\n", encoding="utf-8")


@dataclass(frozen=True, slots=True)
class _AllLaws:
    """What :func:`_all_laws` wrote, and the report's section about it."""

    paths: list[Path]
    section: str


def _measure_laws(
    scenario: Scenario,
    laws: Sequence[str],
    *,
    seed: int,
    runs: int,
    paper_runs: Mapping[str, tuple[FloatArray, FloatArray]],
    paper_status: Mapping[str, str],
    paper_mc: pd.DataFrame,
) -> tuple[dict[str, dict[str, float | str]], dict[str, tuple[FloatArray, FloatArray]]]:
    """Run 0 and the Monte Carlo summary of every law, and run 0's position error norm.

    The paper's laws reuse what the study saved (their trajectories as read back and the
    rows of ``robustness_runs.csv``); every other law flies the same runs ``0..runs-1`` of
    the seed in one batch that keeps run 0's trajectory, with the scenario's gains.

    Returns
    -------
    values : dict of str to dict
        ``{law: {"status": text, ALL_LAWS_RUN0..., MONTE_CARLO_NAMES...}}``.
    errors : dict of str to (numpy.ndarray, numpy.ndarray)
        ``{label: (t, hypot(e_x, e_y))}`` of run 0, s and m.
    """
    values: dict[str, dict[str, float | str]] = {}
    errors: dict[str, tuple[FloatArray, FloatArray]] = {}
    for law in laws:
        if law in paper_runs:
            t, data = paper_runs[law]
            status = paper_status[law]
            frame = paper_mc[paper_mc["controller"] == law]
        else:
            save = Trajectories(runs=(0,))
            batch = simulate(scenario, controller=law, runs=runs, seed=seed, save=save)
            run0 = batch[0]
            t, data, status = run0.t, run0.data, run0.status.label
            frame = batch.to_dataframe()
        metrics = comparison_metrics(t, data, scenario.law(law), scenario)
        row: dict[str, float | str] = {"status": status}
        row.update({name: float(metrics[name]) for name in ALL_LAWS_RUN0})
        row.update(monte_carlo_summary(frame))
        values[law] = row
        errors[law_label(law)] = (t, np.hypot(_channel(data, "e_x"), _channel(data, "e_y")))
    return values, errors


def _all_laws_section(
    scenario: Scenario,
    laws: Sequence[str],
    *,
    seed: int,
    runs: int,
    table_md: str,
    names: tuple[str, str, str],
) -> str:
    """The report's section on every law (``names``: the CSV, Markdown and PNG files)."""
    name_csv, name_md, name_png = names
    others = [law for law in laws if law not in LAWS]
    other_text = ", ".join(f"{law_label(law)} (`{law}`)" for law in others) or "none"
    # the gains as they are, said as they are: the law's defaults unless the scenario sets them
    own = [law for law in others if scenario.law(law).to_dict() != law_class(law)().to_dict()]
    gains_text = (
        "fly with the project's default gains"
        if not own
        else "fly with the project's default gains, except "
        + ", ".join(law_label(law) for law in own)
        + " (the scenario's gains)"
    )
    recorded = all(law in scenario.laws for law in others)
    lines = [
        "",
        "## Every registered law on the same manoeuvre",
        "",
        f"All the laws of the registry but `none`: {', '.join(law_label(law) for law in laws)}. "
        f"Run 0 of seed {seed} (the airship of the tables above) and a Monte Carlo over the "
        f"same {runs} perturbed airships per law (paired: runs 0..{runs - 1} of seed {seed} "
        "for every law). The paper's three laws keep the gains above, so their columns repeat "
        "`comparison.md` and `robustness.md`.",
        "",
        f"The other laws ({other_text}) {gains_text}"
        + (", recorded in `scenario.toml`" if recorded else "")
        + ": they were not tuned to this manoeuvre beyond flying it, so their "
        "numbers compare these defaults, not the best each law can do. No claim above uses "
        "them. Their run 0 is measured on the engine's trajectory in memory with the same "
        "functions as the paper's laws (it is not saved).",
        "",
        f"- Table: `{name_md}` (the same numbers, exact, in `{name_csv}`)",
        f"- Figure: `{name_png}` (position error of run 0 against time, log scale; peak "
        f"speed of run 0 per law with the Monte Carlo median, the band {_fmt(REAL_SPEED[0])}-"
        f"{_fmt(REAL_SPEED[1])} m/s shaded)",
        "",
        *table_md.splitlines()[2:],
        "",
        f"![{name_png}]({name_png})",
        "",
    ]
    return "\n".join(lines)


def _all_laws(
    scenario: Scenario,
    *,
    seed: int,
    runs: int,
    out: Path,
    paper_runs: Mapping[str, tuple[FloatArray, FloatArray]],
    paper_status: Mapping[str, str],
    paper_mc: pd.DataFrame,
) -> _AllLaws:
    """Every registered law but ``none`` on the scenario: run 0 and a paired Monte Carlo.

    See :func:`_measure_laws` for what is simulated and what is reused.

    Returns
    -------
    _AllLaws
        ``all_laws.csv``, ``all_laws.md`` and ``all_laws.png``, and the Markdown section of
        ``report.md`` (starting with a blank line).
    """
    from stratoship import plots

    laws = compared_laws(scenario)
    values, errors = _measure_laws(
        scenario, laws, seed=seed, runs=runs, paper_runs=paper_runs,
        paper_status=paper_status, paper_mc=paper_mc,
    )  # fmt: skip
    path_csv, path_md, path_png = out / "all_laws.csv", out / "all_laws.md", out / "all_laws.png"
    _write_all_laws(path_csv, path_md, values, seed=seed, runs=runs, scenario_name=scenario.name)
    figure = plot_laws(
        errors,
        {law_label(law): float(values[law]["peak_speed"]) for law in laws},
        peak_speed_median={law_label(law): float(values[law]["peak_speed_median"]) for law in laws},
        tolerance=scenario.tolerances.position,
        speed_band=REAL_SPEED,
        speed_band_label="real airships' cruise speeds",
        title=f"Every registered law on the same perturbed airship (run 0 of seed {seed})",
    )
    plots.save_figure(figure, path_png)
    section = _all_laws_section(
        scenario, laws, seed=seed, runs=runs, table_md=path_md.read_text(encoding="utf-8"),
        names=(path_csv.name, path_md.name, path_png.name),
    )  # fmt: skip
    return _AllLaws([path_csv, path_md, path_png], section)


# --------------------------------------------------------------------------- the study


def _json_record(result: SimulationResult) -> str:
    record = result.metrics_record()
    safe = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in record.items()
    }
    return json.dumps(safe, indent=2, allow_nan=False) + "\n"


def _max_rel_diff(a: Mapping[str, float], b: Mapping[str, float], names: Sequence[str]) -> float:
    worst = 0.0
    for name in names:
        x, y = a[name], b[name]
        if math.isnan(x) and math.isnan(y):
            continue
        if math.isnan(x) or math.isnan(y):
            return math.inf
        scale = max(abs(x), abs(y))
        if scale > 0.0:
            worst = max(worst, abs(x - y) / scale)
    return worst


def reproduce(scenario: Scenario, *, out: Path, seed: int = 0, runs: int = 200) -> list[Path]:
    """Reproduce the paper's Section 4 into a directory.

    Parameters
    ----------
    scenario : Scenario
        Normally the ``yang2019`` preset; its gains and choices are used as they are.
    out : Path
        Output directory (created if missing).
    seed : int
        Root seed: run 0 of it is the perturbed airship of the three trajectories (and of
        the all-laws comparison), runs ``0..runs-1`` the Monte Carlo campaign.
    runs : int
        Perturbed airships per law in the robustness campaign and in the all-laws Monte
        Carlo (>= 1).

    Returns
    -------
    list of Path
        Every file written, in the order of the module docstring (``report.md`` is
        written before the ``all_laws`` files, and its last section appended after them).

    Raises
    ------
    ValueError
        If ``runs`` or ``seed`` is invalid.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    import pandas as pd

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    scenario_path = out / "scenario.toml"
    scenario_path.write_text(scenario.to_toml(), encoding="utf-8")
    written.append(scenario_path)

    # 1. run 0 of the seed under every law; save, then read back what was saved
    results: dict[str, SimulationResult] = {}
    cmp: dict[str, dict[str, float]] = {}
    online: dict[str, dict[str, float]] = {}
    arrays: dict[str, tuple[FloatArray, FloatArray]] = {}
    for law in LAWS:
        result = simulate(scenario, controller=law, runs=1, seed=seed,
                          save=Trajectories(every=1))[0]  # fmt: skip
        results[law] = result
        traj_path = _save_trajectory(result, out / f"trajectory_{law}.csv")
        json_path = out / f"metrics_{law}.json"
        json_path.write_text(_json_record(result), encoding="utf-8")
        written += [traj_path, json_path]
        t, data = load_trajectory(traj_path)
        arrays[law] = (t, data)
        metrics = comparison_metrics(t, data, scenario.law(law), scenario)
        metrics.update(_analysis(t, data))
        if law == "fls-ftsmc":
            metrics.update(fls_approximation(t, data))
        cmp[law] = metrics
        record = json.loads(json_path.read_text(encoding="utf-8"))
        online[law] = {k: math.nan if record[k] is None else float(record[k]) for k in METRIC_NAMES}
    consistency = max(_max_rel_diff(cmp[law], online[law], METRIC_NAMES) for law in LAWS)

    # 2. figures
    written += _figures(results, scenario, out)

    # 3. comparison table
    analysis_names = [k for k in cmp["smc"] if k not in METRIC_NAMES and k not in DERIVED_NAMES]
    fls_names = [k for k in cmp["fls-ftsmc"] if k.startswith("fls_")]
    for law in ("smc", "ntsmc"):
        cmp[law].update({k: math.nan for k in fls_names})
    # the paper has no wind and holds no station
    still_air = [k for k in METRIC_NAMES if k not in WIND_METRICS + STATION_METRICS]
    rows = [*still_air, *DERIVED_NAMES, *analysis_names, *fls_names]
    comparison_csv, comparison_md = out / "comparison.csv", out / "comparison.md"
    title = f"Yang (2019) Section 4, run 0 of seed {seed}: the three laws"
    _write_table(comparison_csv, comparison_md, rows, cmp, title, describe=_describe)
    written += [comparison_csv, comparison_md]

    # 4. Monte Carlo robustness
    # (simulate() derives the metrics of DERIVED_NAMES with the scenario's tolerances)
    frames = [
        simulate(scenario, controller=law, runs=runs, seed=seed, save=MetricsOnly()).to_dataframe()
        for law in LAWS
    ]
    runs_csv = out / "robustness_runs.csv"
    pd.concat(frames, ignore_index=True).to_csv(runs_csv, index=False, float_format="%.17g")
    runs_back = _read_csv(runs_csv)
    rob = robustness_summary(runs_back)
    robustness_csv, robustness_md = out / "robustness.csv", out / "robustness.md"
    title = f"Monte Carlo robustness: {runs} perturbed airships per law, seed {seed}"
    _write_table(robustness_csv, robustness_md, _ROBUSTNESS_ROWS, rob, title, unit=_robustness_unit)
    written += [runs_csv, robustness_csv, robustness_md]

    # 5. sensitivity of run 0 to the values the paper does not give (documentation only)
    sensitivity_csv, sensitivity_md = out / "sensitivity.csv", out / "sensitivity.md"
    title = f"One-at-a-time sensitivity of run 0 (seed {seed})"
    _write_sensitivity(sensitivity_csv, sensitivity_md, sensitivity(scenario, seed=seed), title)
    written += [sensitivity_csv, sensitivity_md]

    # 6. the report, from the tables as saved
    cmp_back = _read_table(comparison_csv)
    rob_back = _read_table(robustness_csv)
    figures = [p.name for p in written if p.suffix == ".png"]
    report = out / "report.md"
    report.write_text(
        _report_text(
            scenario,
            seed=seed,
            runs=runs,
            cmp=cmp_back,
            rob=rob_back,
            consistency=consistency,
            comparison_md=comparison_md.read_text(encoding="utf-8"),
            robustness_md=robustness_md.read_text(encoding="utf-8"),
            sensitivity_md=sensitivity_md.read_text(encoding="utf-8"),
            figures=figures,
        ),
        encoding="utf-8",
    )
    written.append(report)

    # 7. every registered law on the same manoeuvre, after everything above (which it
    #    leaves as it was); its section is appended to the report
    comparison = _all_laws(
        scenario, seed=seed, runs=runs, out=out, paper_runs=arrays,
        paper_status={law: results[law].status.label for law in LAWS}, paper_mc=runs_back,
    )  # fmt: skip
    written += comparison.paths
    with report.open("a", encoding="utf-8") as fh:
        fh.write(comparison.section)
    return written
