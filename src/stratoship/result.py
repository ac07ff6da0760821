"""Simulation results: labelled arrays with a status, tables, and files.

:class:`SimulationResult` is one run (its logged signals against time, its metrics and its
status); :class:`BatchResult` is N runs of the same scenario and controller. Both convert
to pandas (``to_dataframe``) and xarray (``to_xarray``) and save as CSV and Parquet.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from stratoship.engine import CHANNELS, Status
from stratoship.params import PARAM_NAMES

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

__all__ = ["BatchResult", "SimulationResult"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop run.

    Attributes
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times, s (empty if only metrics were kept).
    data : numpy.ndarray, shape (n_rows, len(channels))
        Logged signals in the order of ``channels`` (SI units).
    status : Status
        How the run ended.
    steps : int
        Plant steps completed.
    metrics : dict of str to float
        Online metrics of the engine plus the derived ones of :mod:`stratoship.metrics`.
    params : dict of str to float
        The true airship parameters of this run.
    controller : str
        Name of the control law.
    eta0, eta_d : tuple of 3 floats
        Initial and target pose (m, m, rad).
    run : int
        Index of the run in its batch (its seed stream).
    channels : tuple of str
        The columns of ``data``: :data:`stratoship.engine.CHANNELS`, then, for a scenario
        with actuators, their channels (:func:`stratoship.engine.config.actuator_channels`).
    """

    t: FloatArray
    data: FloatArray
    status: Status
    steps: int
    metrics: dict[str, float]
    params: dict[str, float]
    controller: str
    eta0: tuple[float, float, float]
    eta_d: tuple[float, float, float]
    run: int = 0
    channels: tuple[str, ...] = CHANNELS

    def __getitem__(self, channel: str) -> FloatArray:
        """The time series of one channel, e.g. ``result["x"]``."""
        try:
            return self.data[:, self.channels.index(channel)]
        except ValueError:
            raise KeyError(
                f"unknown channel {channel!r}; channels are {list(self.channels)}"
            ) from None

    @property
    def ok(self) -> bool:
        """True if the run completed its horizon."""
        return self.status is Status.OK

    def columns(self) -> dict[str, FloatArray]:
        """The trajectory's columns in order, each (n_rows,): ``t`` (s), then each channel's."""
        out = {"t": self.t}
        out.update({name: self.data[:, i] for i, name in enumerate(self.channels)})
        return out

    def to_dataframe(self) -> pd.DataFrame:
        """The trajectory as a DataFrame: a column ``t`` then one column per channel."""
        import pandas as pd

        frame = pd.DataFrame(self.data, columns=list(self.channels))
        frame.insert(0, "t", self.t)
        return frame

    def to_xarray(self) -> xr.Dataset:
        """The trajectory as an xarray Dataset over ``time``, with status and metrics as attrs."""
        import xarray as xr

        return xr.Dataset(
            {name: ("time", self.data[:, i]) for i, name in enumerate(self.channels)},
            coords={"time": self.t},
            attrs={
                "status": self.status.label,
                "controller": self.controller,
                **{f"metric_{k}": v for k, v in self.metrics.items()},
            },
        )

    def metrics_record(self) -> dict[str, Any]:
        """Status, parameters and metrics as one flat JSON-friendly record."""
        record: dict[str, Any] = {
            "run": self.run,
            "controller": self.controller,
            "status": self.status.label,
            "steps": self.steps,
        }
        record.update({f"param_{k}": v for k, v in self.params.items()})
        record.update(self.metrics)
        return record

    def save(self, directory: str | Path) -> dict[str, Path]:
        """Write ``trajectory.csv``, ``trajectory.parquet`` and ``metrics.json`` in a directory.

        Returns
        -------
        dict of str to Path
            The files written.
        """
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        frame = self.to_dataframe()
        paths = {
            "trajectory.csv": out / "trajectory.csv",
            "trajectory.parquet": out / "trajectory.parquet",
            "metrics.json": out / "metrics.json",
        }
        frame.to_csv(paths["trajectory.csv"], index=False, float_format="%.17g")
        frame.to_parquet(paths["trajectory.parquet"], index=False)
        paths["metrics.json"].write_text(
            json.dumps(_json_safe(self.metrics_record()), indent=2, allow_nan=False) + "\n"
        )
        return paths


@dataclass(frozen=True)
class BatchResult:
    """N runs of one scenario and controller.

    Attributes
    ----------
    t : numpy.ndarray, shape (n_rows,)
        Sample times of the kept rows, s.
    trajectories : numpy.ndarray, shape (n_runs, n_rows, len(channels))
        Logged signals (n_rows = 0 when only metrics were kept).
    metrics : dict of str to numpy.ndarray
        Each metric, shape (n_runs,).
    status : numpy.ndarray of int8, shape (n_runs,)
    steps : numpy.ndarray of int64, shape (n_runs,)
    params : numpy.ndarray, shape (n_runs, 9)
        True airship parameters of each run, in the order of ``PARAM_NAMES``.
    controller : str
    eta0, eta_d : numpy.ndarray, shape (n_runs, 3)
    runs : numpy.ndarray of int64, shape (n_runs,)
        Index of each run's seed stream.
    kept : numpy.ndarray of int64, optional
        The runs (positions in the batch) whose trajectories ``trajectories`` holds, in its
        order; default every run.
    channels : tuple of str
        The columns of ``trajectories`` (see :class:`SimulationResult`).
    """

    t: FloatArray
    trajectories: FloatArray
    metrics: dict[str, FloatArray]
    status: npt.NDArray[np.int8]
    steps: npt.NDArray[np.int64]
    params: FloatArray
    controller: str
    eta0: FloatArray
    eta_d: FloatArray
    runs: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    kept: npt.NDArray[np.int64] | None = None
    channels: tuple[str, ...] = CHANNELS

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def __getitem__(self, i: int) -> SimulationResult:
        """Run ``i`` of the batch as a :class:`SimulationResult`."""
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"run index {i} out of range for a batch of {n}")
        i = i % n
        t, data = self.t, None
        if self.kept is None:
            data = self.trajectories[i]
        else:
            slots = np.flatnonzero(self.kept == i)
            if slots.size:
                data = self.trajectories[int(slots[0])]
        if data is None:  # a run whose trajectory was not kept: its metrics only
            t, data = np.zeros(0), np.zeros((0, len(self.channels)))
        return SimulationResult(
            t=t,
            data=data,
            status=Status(int(self.status[i])),
            steps=int(self.steps[i]),
            metrics={k: float(v[i]) for k, v in self.metrics.items()},
            params=dict(zip(PARAM_NAMES, map(float, self.params[i]), strict=True)),
            controller=self.controller,
            eta0=_triple(self.eta0[i]),
            eta_d=_triple(self.eta_d[i]),
            run=int(self.runs[i]) if self.runs.size else i,
            channels=self.channels,
        )

    @property
    def success_rate(self) -> float:
        """Fraction of runs that completed their horizon."""
        return float(np.mean(self.status == Status.OK)) if len(self) else math.nan

    def to_dataframe(self) -> pd.DataFrame:
        """One row per run: run, controller, status, steps, drawn parameters, metrics."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def columns(self) -> dict[str, Any]:
        """:meth:`to_dataframe`'s columns in order, each of length ``len(self)``: ``run``,
        ``controller``, ``status`` (labels), ``steps``, ``param_*``, then the metrics."""
        columns: dict[str, Any] = {
            "run": self.runs if self.runs.size else np.arange(len(self)),
            "controller": [self.controller] * len(self),
            "status": [Status(int(s)).label for s in self.status],
            "steps": self.steps,
        }
        for j, name in enumerate(PARAM_NAMES):
            columns[f"param_{name}"] = self.params[:, j]
        columns.update(self.metrics)
        return columns

    def to_xarray(self) -> xr.Dataset:
        """Trajectories and metrics as an xarray Dataset over ``(run, time)`` and ``run``."""
        import xarray as xr

        run = self.runs if self.runs.size else np.arange(len(self))
        if self.kept is not None:
            raise ValueError(
                "to_xarray needs every run's trajectory; this batch kept "
                f"{len(self.kept)} of {len(self)} (save=Trajectories(runs=...))"
            )
        data_vars: dict[str, Any] = {
            name: (("run", "time"), self.trajectories[:, :, i])
            for i, name in enumerate(self.channels)
        }
        data_vars.update({k: ("run", v) for k, v in self.metrics.items()})
        data_vars["status"] = ("run", self.status)
        return xr.Dataset(data_vars, coords={"run": run, "time": self.t},
                          attrs={"controller": self.controller})  # fmt: skip

    def save(self, directory: str | Path) -> dict[str, Path]:
        """Write ``runs.csv`` and ``runs.parquet`` (one row per run) in a directory."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        frame = self.to_dataframe()
        paths = {"runs.csv": out / "runs.csv", "runs.parquet": out / "runs.parquet"}
        frame.to_csv(paths["runs.csv"], index=False, float_format="%.17g")
        frame.to_parquet(paths["runs.parquet"], index=False)
        return paths


def _triple(values: npt.ArrayLike) -> tuple[float, float, float]:
    a = np.asarray(values, dtype=np.float64)
    return float(a[0]), float(a[1]), float(a[2])


def _json_safe(record: Mapping[str, Any]) -> dict[str, Any]:
    """Replace non-finite floats by None so the JSON is standard."""
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in record.items()
    }
