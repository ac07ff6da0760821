"""Figures of a campaign: distributions per controller, not one curve (matplotlib, lazily).

* :func:`ecdfs` - empirical CDFs of settling time and of chattering per controller;
* :func:`settling_scatter` - settling time against each drawn parameter (relative
  deviation from nominal) and each dispersed state component;
* :func:`error_bands` - median and 5-95 % band of x_e, y_e, psi_e against time.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np
import pandas as pd

from stratoship.plots import DISPLAY_NAMES, save_figure

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes

__all__ = ["ecdfs", "error_bands", "settling_scatter"]

_COLOURS: Final = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def _label(name: str) -> str:
    return DISPLAY_NAMES.get(name, name)


def _ecdf(ax: Axes, values: np.ndarray, n_total: int, **kwargs: object) -> None:
    """A step ECDF over ``n_total`` runs: runs without a finite value never arrive."""
    v = np.sort(values[np.isfinite(values)])
    if v.size == 0:
        return
    y = np.arange(1, v.size + 1) / n_total
    ax.step(np.concatenate([[v[0]], v]), np.concatenate([[0.0], y]), where="post", **kwargs)  # type: ignore[arg-type]


def ecdfs(table: pd.DataFrame, controllers: list[str], path: Path) -> Path:
    """ECDFs of settling time and of the chattering of tau and a, per controller.

    Parameters
    ----------
    table : pandas.DataFrame
        The per-run table.
    controllers : list of str
    path : pathlib.Path
        PNG to write.

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15.0, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    panels = (
        ("settling_time", "Settling time (s)", False),
        ("chatter_tau_uv", r"Chattering of $\tau_u + \tau_v$ (N/s)", True),
        ("chatter_a_xy", r"Chattering of $a_x + a_y$ (m/s$^3$)", True),
    )
    for ax, (column, xlabel, log) in zip(axes, panels, strict=True):
        for k, name in enumerate(controllers):
            t = table[table["controller"] == name]
            values = t[column].to_numpy(dtype=np.float64)
            if column == "settling_time":
                values = np.where(t["status"].to_numpy() == "ok", values, np.nan)
            _ecdf(ax, values, len(t), color=_COLOURS[k % len(_COLOURS)], label=_label(name))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("Fraction of runs")
        ax.set_ylim(0.0, 1.02)
        ax.grid(True, alpha=0.3)
        if log:
            ax.set_xscale("log")
    axes[0].set_title("Settling time (unsettled runs never reach the top)")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="lower right")
    axes[1].set_title("Chattering index of the force")
    axes[2].set_title("Chattering index of the acceleration command")
    return save_figure(fig, path)


def settling_scatter(
    table: pd.DataFrame,
    controllers: list[str],
    parameters: list[str],
    nominal: Mapping[str, float],
    dispersed: list[str],
    path: Path,
) -> Path:
    """Settling time against each drawn parameter and each dispersed state component.

    Parameters
    ----------
    table : pandas.DataFrame
    controllers : list of str
    parameters : list of str
        Drawn parameters; plotted as the relative deviation ``p / p_nominal - 1``.
    nominal : mapping of str to float
        Nominal parameter values.
    dispersed : list of str
        Dispersed initial-state and target components (plotted as drawn).
    path : pathlib.Path

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.figure import Figure

    names = [*parameters, *dispersed]
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    fig = Figure(figsize=(5.0 * cols, 3.6 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    size = max(1.0, 12.0 / math.sqrt(max(1, len(table) / max(1, len(controllers)) / 100)))
    for ax, name in zip(axes, names, strict=False):
        for k, law in enumerate(controllers):
            t = table[(table["controller"] == law) & (table["status"] == "ok")]
            x = t[name].to_numpy(dtype=np.float64)
            if name in parameters and nominal.get(name):
                x = x / nominal[name] - 1.0
            ax.scatter(
                x, t["settling_time"], s=size, alpha=0.5, color=_COLOURS[k % len(_COLOURS)],
                label=_label(law), rasterized=True, linewidths=0,
            )  # fmt: skip
        ax.set_xlabel(f"{name}: relative deviation" if name in parameters else f"{name} (drawn)")
        ax.set_ylabel("Settling time (s)")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="best", markerscale=3)
    fig.suptitle("Settling time against the draws (completed runs; unsettled ones not shown)")
    return save_figure(fig, path)


def error_bands(bands: Mapping[str, xr.Dataset], path: Path) -> Path:
    """Median and 5-95 % band over runs of x_e, y_e, psi_e against time, per controller.

    Parameters
    ----------
    bands : mapping of str to xarray.Dataset
        Saved trajectories of each controller (dims ``run``, ``time``).
    path : pathlib.Path

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15.0, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    labels = (r"$x_e$ (m)", r"$y_e$ (m)", r"$\psi_e$ (rad)")
    for ax, channel, ylabel in zip(axes, ("e_x", "e_y", "e_psi"), labels, strict=True):
        for k, (law, ds) in enumerate(bands.items()):
            values = ds[channel].to_numpy().astype(np.float64)
            t = ds["time"].to_numpy()
            colour = _COLOURS[k % len(_COLOURS)]
            with warnings.catch_warnings():  # a time where every run has stopped: NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, mid, hi = np.nanpercentile(values, [5, 50, 95], axis=0)
            ax.fill_between(t, lo, hi, color=colour, alpha=0.25, linewidth=0)
            ax.plot(t, mid, color=colour, lw=1.2, label=f"{_label(law)} (median, 5-95 %)")
        ax.set_xlabel("Time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    fig.suptitle("Error bands over the runs")
    return save_figure(fig, path)
