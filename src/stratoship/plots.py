"""Figures of a run and comparisons of runs (matplotlib, imported lazily).

The figures are built as plain :class:`matplotlib.figure.Figure` objects, without pyplot:
no global state, no GUI, safe with the Agg backend and in threads. Display one in a
notebook by leaving it as a cell's value, or write it with :func:`save_figure`.

* :func:`plot_run` - the panels of the paper's Fig. 4 and 5 for any run: (a) the path in
  the horizontal plane, (b) the errors, (c) the control inputs, plus the sliding variables
  and the Lyapunov function ``V = s^T s / 2``;
* :func:`plot_acceleration` - the earth-frame acceleration commands and the lumped
  uncertainty ``f`` against the fuzzy estimate ``f_hat`` (FLS-FTSMC);
* :func:`plot_comparison` - error norms of several runs on one set of axes.

Units are SI, angles in radians (as the paper's figures).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt

from stratoship.engine import Status, Tolerances

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from stratoship.result import SimulationResult

__all__ = ["DISPLAY_NAMES", "plot_acceleration", "plot_comparison", "plot_run", "save_figure"]

#: How each control law is named in titles and legends.
DISPLAY_NAMES: Final[dict[str, str]] = {
    "smc": "SMC",
    "ntsmc": "NTSMC",
    "fls-ftsmc": "FLS-FTSMC",
    "none": "no control",
}

_TIME_LABEL: Final = "Time (s)"
_ERROR_LABELS: Final = (r"$x_e$ (m)", r"$y_e$ (m)", r"$\psi_e$ (rad)")
_TAU_LABELS: Final = (r"$\tau_u$ (N)", r"$\tau_v$ (N)", r"$\tau_r$ (N m)")
_AXES: Final = ("x", "y", "psi")
_AXIS_TEX: Final = ("x", "y", r"\psi")
_ACC_UNITS: Final = ("m/s$^2$", "m/s$^2$", "rad/s$^2$")
#: Units of the sliding variable: s = e_dot + alpha e (SMC) or e + sig(e_dot)^(p/q) / lambda.
_S_UNITS: Final[dict[str, tuple[str, str, str]]] = {
    "smc": ("m/s", "m/s", "rad/s"),
    "ntsmc": ("m", "m", "rad"),
    "fls-ftsmc": ("m", "m", "rad"),
}
_LW: Final = 1.0


def _display_name(controller: str) -> str:
    """The law's name as titles and legends show it (``"fls-ftsmc"`` -> ``"FLS-FTSMC"``)."""
    return DISPLAY_NAMES.get(controller, controller)


def _require_trajectory(result: SimulationResult) -> None:
    """Raise ValueError for a metrics-only result."""
    if result.t.shape[0] == 0:
        raise ValueError(
            "the result holds no trajectory (metrics only); run with save=Trajectories()"
        )


def _default_title(result: SimulationResult) -> str:
    """Law, start and target; and how the run ended if it did not complete."""
    x0, y0, _ = result.eta0
    xd, yd, psid = result.eta_d
    title = (
        f"{_display_name(result.controller)}: from ({x0:g} m, {y0:g} m) "
        f"to ({xd:g} m, {yd:g} m, {psid:g} rad)"
    )
    if result.status is not Status.OK:
        title += f" - {result.status.label} after {_last_finite_time(result):g} s"
    return title


def _last_finite_time(result: SimulationResult) -> float:
    """Time of the last saved row before a stopped run's NaN rows, s."""
    finite = np.flatnonzero(np.all(np.isfinite(result.data), axis=1))
    return float(result.t[finite[-1]]) if finite.size else float("nan")


def _plot_path(ax: Axes, result: SimulationResult) -> None:
    """Panel (a): the path in the horizontal plane, start and target marked."""
    x, y = result["x"], result["y"]
    ax.plot(x, y, color="C0", linewidth=_LW, label="path")
    x0, y0 = result.eta0[0], result.eta0[1]
    xd, yd = result.eta_d[0], result.eta_d[1]
    ax.plot([x0], [y0], "o", color="C2", markersize=7, label="initial position")
    ax.plot([xd], [yd], "*", color="C3", markersize=12, label="target")
    ax.annotate("Initial position", (x0, y0), xytext=(8, -14), textcoords="offset points")
    ax.annotate("End position", (xd, yd), xytext=(-40, 10), textcoords="offset points")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_title("(a) Positioning process")


def _envelope(
    t: npt.NDArray[np.float64], y: npt.NDArray[np.float64], buckets: int = 2000
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Decimate a long signal for display, keeping its envelope.

    The samples are cut into ``buckets`` consecutive groups and each keeps its minimum and
    its maximum, in time order: a chattering signal (sign() switching every sample) draws
    the same band as with every sample, at a fraction of the rendering cost. Signals of at
    most ``4 * buckets`` samples are returned unchanged; NaN samples stay NaN (gaps).
    """
    n = len(y)
    if n <= 4 * buckets:
        return t, y
    width = -(-n // buckets)
    padded = np.concatenate([np.asarray(y, dtype=np.float64), np.full(buckets * width - n, np.nan)])
    rows = padded.reshape(buckets, width)
    nan = np.isnan(rows)
    lo = np.argmin(np.where(nan, np.inf, rows), axis=1)
    hi = np.argmax(np.where(nan, -np.inf, rows), axis=1)
    base = np.arange(buckets) * width
    idx = np.stack([base + np.minimum(lo, hi), base + np.maximum(lo, hi)], axis=1).ravel()
    idx = idx[idx < n]
    return t[idx], np.asarray(y, dtype=np.float64)[idx]


def _plot_column(
    axes: Sequence[Axes],
    t: npt.NDArray[np.float64],
    series: Sequence[npt.NDArray[np.float64]],
    labels: Sequence[str],
    title: str,
    color: str,
) -> None:
    """Three stacked time plots sharing the time axis."""
    for ax, y, label in zip(axes, series, labels, strict=True):
        ax.plot(*_envelope(t, y), color=color, linewidth=_LW)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel(_TIME_LABEL)
    axes[0].set_title(title)


def plot_run(result: SimulationResult, *, title: str | None = None) -> Figure:
    """The panels of the paper's Fig. 4 and 5 for one run, plus s(t) and V(t).

    Layout (a 3 x 4 grid): the xy path (two rows) above V(t) on a log scale; then a column
    each of the errors x_e, y_e, psi_e, of the control inputs tau_u, tau_v, tau_r and of the
    sliding variables s_x, s_y, s_psi against time.

    Parameters
    ----------
    result : SimulationResult
        A run saved with trajectories (any decimation).
    title : str, optional
        The figure's title; default names the law, the start and the target.

    Returns
    -------
    matplotlib.figure.Figure
        Eleven axes: path, V, three errors, three controls, three sliding variables.

    Raises
    ------
    ValueError
        If the result holds no trajectory.
    """
    from matplotlib.figure import Figure

    _require_trajectory(result)
    fig = Figure(figsize=(18.0, 9.5), layout="constrained")
    grid = fig.add_gridspec(3, 4, width_ratios=(1.35, 1.0, 1.0, 1.0))
    t = result.t

    ax_path = fig.add_subplot(grid[0:2, 0])
    _plot_path(ax_path, result)

    ax_v = fig.add_subplot(grid[2, 0])
    ax_v.plot(*_envelope(t, result["V"]), color="C4", linewidth=_LW)
    ax_v.set_yscale("log", nonpositive="mask")
    ax_v.set_xlabel(_TIME_LABEL)
    ax_v.set_ylabel(r"$V = \frac{1}{2} s^\top s$")
    ax_v.grid(True, which="major", alpha=0.3)
    ax_v.set_title("Lyapunov function")

    def column(col: int) -> list[Axes]:
        first = fig.add_subplot(grid[0, col])
        return [first, *(fig.add_subplot(grid[row, col], sharex=first) for row in (1, 2))]

    _plot_column(column(1), t, [result[f"e_{ax}"] for ax in _AXES], _ERROR_LABELS,
                 "(b) Positioning errors", "C0")  # fmt: skip
    _plot_column(column(2), t, [result[f"tau_{ax}"] for ax in ("u", "v", "r")], _TAU_LABELS,
                 "(c) Control inputs", "C1")  # fmt: skip
    units = _S_UNITS.get(result.controller)
    s_labels = [
        f"$s_{{{tex}}}$" + (f" ({unit})" if units else "")
        for tex, unit in zip(_AXIS_TEX, units or ("", "", ""), strict=True)
    ]
    _plot_column(column(3), t, [result[f"s_{ax}"] for ax in _AXES], s_labels,
                 "Sliding variables", "C2")  # fmt: skip

    fig.suptitle(_default_title(result) if title is None else title)
    return fig


def plot_acceleration(result: SimulationResult, *, title: str | None = None) -> Figure:
    """Earth-frame acceleration commands, and the lumped uncertainty against its estimate.

    Left column: ``a_x``, ``a_y``, ``a_psi``, the laws' acceleration commands (the paper's
    "tau" of the unit-inertia form (20)-(22)). Right column: the lumped term
    ``f = eta_ddot - a`` the plant actually adds, and, for FLS-FTSMC, the fuzzy estimate
    ``f_hat = Theta^T xi(x)`` of (29), which (30) subtracts.

    Parameters
    ----------
    result : SimulationResult
        A run saved with trajectories.
    title : str, optional
        The figure's title; default names the law.

    Returns
    -------
    matplotlib.figure.Figure
        Six axes: three acceleration commands, three f (and f_hat) panels.

    Raises
    ------
    ValueError
        If the result holds no trajectory.
    """
    from matplotlib.figure import Figure

    _require_trajectory(result)
    fig = Figure(figsize=(13.0, 8.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    t = result.t
    has_estimate = result.controller == "fls-ftsmc"
    for i, (ax_name, tex, unit) in enumerate(zip(_AXES, _AXIS_TEX, _ACC_UNITS, strict=True)):
        ax_a, ax_f = axes[i, 0], axes[i, 1]
        ax_a.plot(*_envelope(t, result[f"a_{ax_name}"]), color="C0", linewidth=_LW)
        ax_a.set_ylabel(f"$a_{{{tex}}}$ ({unit})")
        ax_f.plot(*_envelope(t, result[f"f_{ax_name}"]), color="C3", linewidth=_LW, label="$f$")
        if has_estimate:
            ax_f.plot(*_envelope(t, result[f"f_hat_{ax_name}"]), "--", color="C0",
                      linewidth=_LW, alpha=0.85, label=r"$\hat f$")  # fmt: skip
        ax_f.set_ylabel(f"$f_{{{tex}}}$ ({unit})")
        for ax in (ax_a, ax_f):
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(_TIME_LABEL)
    axes[0, 0].set_title("Acceleration commands")
    axes[0, 1].set_title(
        r"Lumped uncertainty $f = \ddot\eta - a$"
        + (r" and its estimate $\hat f$" if has_estimate else "")
    )
    axes[0, 1].legend(loc="upper right")
    fig.suptitle(
        f"{_display_name(result.controller)}: earth-frame accelerations" if title is None else title
    )
    return fig


def plot_comparison(
    results: Sequence[SimulationResult],
    *,
    labels: Sequence[str] | None = None,
    tolerances: Tolerances | None = None,
    title: str | None = None,
) -> Figure:
    """Overlay the error norms of several runs (e.g. one per law), log scale.

    Top: the position error ``hypot(x_e, y_e)``; bottom: ``|psi_e|``; both against time.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs, each saved with trajectories.
    labels : sequence of str, optional
        Legend entries, one per run; default the laws' names.
    tolerances : Tolerances, optional
        If given, the settling tolerances are drawn as dashed lines.
    title : str, optional
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes sharing the time axis.

    Raises
    ------
    ValueError
        If there is no run, a run holds no trajectory or the labels do not match.
    """
    from matplotlib.figure import Figure

    if not results:
        raise ValueError("plot_comparison needs at least one result")
    names = [_display_name(r.controller) for r in results] if labels is None else list(labels)
    if len(names) != len(results):
        raise ValueError(f"got {len(names)} labels for {len(results)} results")
    for result in results:
        _require_trajectory(result)

    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    ax_pos, ax_yaw = fig.subplots(2, 1, sharex=True)
    for i, (result, name) in enumerate(zip(results, names, strict=True)):
        ax_pos.plot(result.t, np.hypot(result["e_x"], result["e_y"]), color=f"C{i % 10}",
                    linewidth=_LW, label=name)  # fmt: skip
        ax_yaw.plot(
            result.t, np.abs(result["e_psi"]), color=f"C{i % 10}", linewidth=_LW, label=name
        )
    if tolerances is not None:
        ax_pos.axhline(tolerances.position, color="0.4", linestyle="--", linewidth=0.8,
                       label="tolerance")  # fmt: skip
        ax_yaw.axhline(tolerances.yaw, color="0.4", linestyle="--", linewidth=0.8,
                       label="tolerance")  # fmt: skip
    ax_pos.set_ylabel(r"$\sqrt{x_e^2 + y_e^2}$ (m)")
    ax_yaw.set_ylabel(r"$|\psi_e|$ (rad)")
    ax_yaw.set_xlabel(_TIME_LABEL)
    for ax in (ax_pos, ax_yaw):
        ax.set_yscale("log", nonpositive="mask")
        ax.grid(True, which="major", alpha=0.3)
    ax_pos.legend(loc="upper right")
    fig.suptitle("Positioning errors" if title is None else title)
    return fig


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write a figure as PNG at 150 dpi and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (from this module or from pyplot).
    path : str or Path
        Destination file; missing parent folders are created.

    Returns
    -------
    Path
        The file written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=150, format="png")
    if fig.canvas.manager is not None:  # a pyplot figure: release it from pyplot's registry
        import matplotlib.pyplot as plt

        plt.close(fig)
    else:
        fig.clear()
    return out
