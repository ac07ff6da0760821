"""Tables of results as CSV, Parquet, NetCDF or MATLAB files, with the channels' units.

``stratoship simulate --format FORMAT`` writes the trajectory of run 0 (and, for a batch,
the per-run table) in one of :data:`FORMATS`; ``stratoship campaign --format mat`` adds the
campaign's per-run table and summary as ``.mat`` files. Each format keeps the column names
and their order, the values bit for bit, and (where the format has a place for them) the
units of :func:`channel_units`:

========  ==============  ===============================================================
format    file            where the units are
========  ==============  ===============================================================
csv       ``NAME.csv``    nowhere (the file is byte for byte what it always was)
parquet   ``NAME.parquet``  ``pandas.read_parquet(path).attrs["units"]``
netcdf    ``NAME.nc``     each variable's ``units`` attribute (CF convention)
mat       ``NAME.mat``    the ``units`` struct: one field per column, its unit string
========  ==============  ===============================================================

A trajectory's NetCDF file has the dimension ``time`` (the column ``t``, as
:meth:`SimulationResult.to_xarray` builds it); a table's has the dimension ``row``. A
``.mat`` file holds one column vector (float or integer) or cell array of strings (text
columns) per column, named as the column, plus ``columns`` (a cell array of the names in
order), ``units`` and ``attrs`` (a struct of the table's metadata: controller, status, ...).
NetCDF is written by xarray's default engine (netCDF4 or h5netcdf if installed, else
SciPy's netCDF-3 writer, which stores 64-bit integers as 32-bit ones: the values of a
results table fit).
"""

from __future__ import annotations

import re
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, TypeAlias

import numpy as np

from stratoship.engine import CHANNELS

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

    from stratoship.result import SimulationResult

__all__ = [
    "CAMPAIGN_FORMATS",
    "CHANNEL_UNITS",
    "EXTENSIONS",
    "FORMATS",
    "ExportError",
    "channel_units",
    "check_format",
    "export_campaign",
    "find_trajectory",
    "read_table",
    "write_table",
    "write_trajectory",
]

#: The formats of ``stratoship simulate --format``, the first the default.
FORMATS: Final[tuple[str, ...]] = ("csv", "parquet", "netcdf", "mat")
#: The file extension of each format.
EXTENSIONS: Final[Mapping[str, str]] = {
    "csv": ".csv",
    "parquet": ".parquet",
    "netcdf": ".nc",
    "mat": ".mat",
}
#: The formats of ``stratoship campaign --format``: the Parquet dataset alone (default), or
#: also ``runs.mat`` and ``summary.mat``.
CAMPAIGN_FORMATS: Final[tuple[str, ...]] = ("parquet", "mat")

#: SI unit of the time column ``t`` and of every logged channel
#: (:data:`stratoship.engine.CHANNELS`). The sliding variables ``s_*`` are what the law
#: reports in their place: their unit is the law's (:func:`channel_units`), and
#: ``V = s^T s / 2`` sums the squares of the three axes' (mixed) units.
CHANNEL_UNITS: Final[Mapping[str, str]] = {
    "t": "s",
    "x": "m", "y": "m", "psi": "rad",
    "u": "m/s", "v": "m/s", "r": "rad/s",
    "tau_u": "N", "tau_v": "N", "tau_r": "N m",
    "a_x": "m/s^2", "a_y": "m/s^2", "a_psi": "rad/s^2",
    "s_x": "law-defined", "s_y": "law-defined", "s_psi": "law-defined",
    "V": "mixed (s^T s / 2)",
    "f_hat_x": "m/s^2", "f_hat_y": "m/s^2", "f_hat_psi": "rad/s^2",
    "f_x": "m/s^2", "f_y": "m/s^2", "f_psi": "rad/s^2",
    "e_x": "m", "e_y": "m", "e_psi": "rad",
    "wind_x": "m/s", "wind_y": "m/s", "airspeed": "m/s", "turb_u": "m/s", "turb_v": "m/s",
}  # fmt: skip
#: Units of the sliding variable of the laws whose ``s`` has one fixed definition
#: (docs/model.md): ``s = e_dot + alpha e`` (SMC), ``e + sig(e_dot)^(p/q) / lambda``
#: (NTSMC, FLS-FTSMC).
_S_UNITS: Final[Mapping[str, tuple[str, str, str]]] = {
    "smc": ("m/s", "m/s", "rad/s"),
    "ntsmc": ("m", "m", "rad"),
    "fls-ftsmc": ("m", "m", "rad"),
}
_MAT_NAME: Final = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,62}")
#: The variables of a ``.mat`` file besides the columns.
_MAT_RESERVED: Final = ("columns", "units", "attrs")
#: MATLAB's keywords (``iskeyword``), which cannot name a variable.
_MATLAB_KEYWORDS: Final = frozenset((
    "break", "case", "catch", "classdef", "continue", "else", "elseif", "end", "for",
    "function", "global", "if", "otherwise", "parfor", "persistent", "return", "spmd",
    "switch", "try", "while",
))  # fmt: skip

Metadata: TypeAlias = Mapping[str, str | int | float]


class ExportError(ValueError):
    """A format, file or column that cannot be written or read; the message names it."""


def check_format(value: str, *, option: str = "--format",
                 allowed: tuple[str, ...] = FORMATS) -> str:  # fmt: skip
    """Return ``value`` if it is one of ``allowed``.

    Parameters
    ----------
    value : str
        The format asked for.
    option : str
        How the error message names the option.
    allowed : tuple of str
        The accepted formats (default :data:`FORMATS`).

    Returns
    -------
    str
        ``value``.

    Raises
    ------
    ExportError
        ``--format must be one of ['csv', ...], got 'xlsx'``.
    """
    if value not in allowed:
        raise ExportError(f"{option} must be one of {list(allowed)}, got {value!r}")
    return value


#: Units of the actuator channels (:func:`stratoship.engine.config.actuator_channels`): the
#: fixed ones, then by the prefix of the per-actuator ones.
_ACTUATOR_UNITS: Final[Mapping[str, str]] = {
    "tau_cmd_u": "N", "tau_cmd_v": "N", "tau_cmd_r": "N m",
    "alloc_res_u": "N", "alloc_res_v": "N", "alloc_res_r": "N m",
    "saturated": "1", "power": "W",
}  # fmt: skip
_ACTUATOR_PREFIX_UNITS: Final = (("thrust_cmd_", "N"), ("thrust_", "N"),
                                 ("angle_cmd_", "rad"), ("angle_", "rad"),
                                 ("delta_", "rad"))  # fmt: skip


def channel_units(
    controller: str | None = None, channels: Sequence[str] = CHANNELS
) -> dict[str, str]:
    """The unit of ``t`` and of every channel, for a run of ``controller``.

    Parameters
    ----------
    controller : str, optional
        The law's name: the paper's laws give ``s_x, s_y, s_psi`` their units; any other
        law's (or none) are ``"law-defined"``.
    channels : sequence of str
        The run's channels (default :data:`CHANNELS`; a scenario with actuators adds
        theirs).

    Returns
    -------
    dict of str to str
        Column name to unit string, in the order ``t``, then ``channels``.
    """
    units = dict(CHANNEL_UNITS)
    units.update(_ACTUATOR_UNITS)
    s_units = _S_UNITS.get(controller or "")
    if s_units is not None:
        units.update(zip(("s_x", "s_y", "s_psi"), s_units, strict=True))
    out = {}
    for name in ("t", *channels):
        unit = units.get(name)
        if unit is None:
            unit = next((u for prefix, u in _ACTUATOR_PREFIX_UNITS if name.startswith(prefix)),
                        "")  # fmt: skip
        out[name] = unit
    return out


def write_trajectory(result: SimulationResult, directory: str | Path,
                     fmt: str = "csv") -> Path:  # fmt: skip
    """Write a run's trajectory as ``DIRECTORY/trajectory.EXT``.

    Parameters
    ----------
    result : SimulationResult
        The run (its rows: ``t`` then :data:`CHANNELS`).
    directory : str or pathlib.Path
        An existing directory.
    fmt : {"csv", "parquet", "netcdf", "mat"}
        The format; ``csv`` writes the bytes ``stratoship simulate`` always wrote.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ExportError
        If ``fmt`` is not one of :data:`FORMATS`.
    """
    fmt = check_format(fmt)
    attrs: dict[str, str | int | float] = {
        "controller": result.controller,
        "status": result.status.label,
        "run": result.run,
    }
    path = Path(directory) / f"trajectory{EXTENSIONS[fmt]}"
    write_table(result.columns() if fmt == "csv" else result.to_dataframe(), path, fmt,
                units=channel_units(result.controller, result.channels), attrs=attrs,
                dim="time", index="t")  # fmt: skip
    return path


def write_table(
    frame: pd.DataFrame | Mapping[str, Any],
    path: str | Path,
    fmt: str,
    *,
    units: Mapping[str, str] | None = None,
    attrs: Metadata | None = None,
    dim: str = "row",
    index: str | None = None,
) -> Path:
    """Write a table (columns of floats, integers or text) in one format.

    Parameters
    ----------
    frame : pandas.DataFrame, shape (n_rows, n_columns), or mapping of str to 1-D array
        The table (a DataFrame's index is not written), or its columns in order: a CSV is
        then written without pandas (:func:`stratoship.csv_io.write_columns`).
    path : str or pathlib.Path
        The file (its extension is not checked).
    fmt : {"csv", "parquet", "netcdf", "mat"}
        The format.
    units : mapping of str to str, optional
        Unit of some or all columns.
    attrs : mapping of str to str, int or float, optional
        Metadata of the whole table (not written to CSV).
    dim : str
        NetCDF only: the name of the row dimension.
    index : str, optional
        NetCDF only: the column that becomes the coordinate of ``dim`` (``t`` for a
        trajectory, whose ``dim`` is then ``time``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ExportError
        If ``fmt`` is unknown, or (``mat``) a column name is no MATLAB variable name.
    """
    fmt = check_format(fmt)
    out = Path(path)
    units = dict(units or {})
    meta = dict(attrs or {})
    if fmt == "csv":
        from stratoship.csv_io import write_columns, write_csv

        # the bytes of to_csv(index=False, float_format="%.17g")
        if isinstance(frame, Mapping):
            write_columns(frame, out)
        else:
            write_csv(frame, out)
        return out
    if isinstance(frame, Mapping):
        import pandas as pd

        frame = pd.DataFrame(dict(frame))
    if fmt == "parquet":
        copy = frame.copy(deep=False)
        table_attrs: dict[Hashable, Any] = {key: value for key, value in meta.items()}
        table_attrs["units"] = {k: v for k, v in units.items() if k in frame.columns}
        copy.attrs = table_attrs
        copy.to_parquet(out, index=False)
    elif fmt == "netcdf":
        _to_xarray(frame, units, meta, dim=dim, index=index).to_netcdf(out)
    else:
        _write_mat(frame, out, units, meta)
    return out


def _to_xarray(frame: pd.DataFrame, units: Mapping[str, str], attrs: Metadata, *,
               dim: str, index: str | None) -> xr.Dataset:  # fmt: skip
    """The table as a Dataset over ``dim``, ``index`` its coordinate, units as attributes."""
    import xarray as xr

    def variable(name: str) -> xr.Variable:
        values = frame[name].to_numpy()
        if values.dtype.kind not in "biuf":  # text
            values = values.astype(str)
        var_attrs = {"units": units[name]} if name in units else {}
        return xr.Variable((dim,), values, attrs=var_attrs)

    columns = [str(c) for c in frame.columns]
    data_vars = {name: variable(name) for name in columns if name != index}
    coords = {dim: variable(index)} if index is not None else {}
    return xr.Dataset(data_vars, coords=coords,
                      attrs={**attrs, "columns": ",".join(columns)})  # fmt: skip


def _write_mat(frame: pd.DataFrame, path: Path, units: Mapping[str, str],
               attrs: Metadata) -> None:  # fmt: skip
    """One variable per column, ``columns``, ``units`` and ``attrs`` (scipy.io.savemat)."""
    import scipy.io

    columns = [str(c) for c in frame.columns]
    for name in columns:
        if not _MAT_NAME.fullmatch(name) or name in _MATLAB_KEYWORDS or name in _MAT_RESERVED:
            raise ExportError(
                f"--format mat: column {name!r} is no MATLAB variable name (a letter, then "
                f"letters, digits or _, at most 63; not a keyword nor one of {_MAT_RESERVED})"
            )
    variables: dict[str, object] = {}
    for name in columns:
        values = frame[name].to_numpy()
        if values.dtype.kind not in "biuf":  # text: a cell array of char rows
            values = np.array([str(v) for v in values], dtype=object)
        variables[name] = values
    variables["columns"] = np.array(columns, dtype=object)
    variables["units"] = {name: units[name] for name in columns if name in units}
    variables["attrs"] = dict(attrs)
    scipy.io.savemat(path, variables, appendmat=False, oned_as="column", do_compression=True)


def find_trajectory(directory: str | Path) -> Path:
    """The trajectory file of a ``stratoship simulate`` output directory.

    Parameters
    ----------
    directory : str or pathlib.Path
        The run directory.

    Returns
    -------
    pathlib.Path
        ``trajectory.csv``, else ``.parquet``, ``.nc`` or ``.mat``: the first that exists.

    Raises
    ------
    ExportError
        If the directory does not exist or holds no trajectory file.
    """
    root = Path(directory)
    if not root.is_dir():
        raise ExportError(f"RUN_DIR: no such directory, got {str(root)!r}")
    for fmt in FORMATS:
        path = root / f"trajectory{EXTENSIONS[fmt]}"
        if path.is_file():
            return path
    names = ", ".join(f"trajectory{EXTENSIONS[f]}" for f in FORMATS)
    raise ExportError(f"RUN_DIR: holds none of {names} (a stratoship simulate --out), "
                      f"got {str(root)!r}")  # fmt: skip


def read_table(path: str | Path) -> tuple[pd.DataFrame, dict[str, str]]:
    """Read back a table written by :func:`write_table`, by the file's extension.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.csv``, ``.parquet``, ``.nc`` or ``.mat`` file.

    Returns
    -------
    frame : pandas.DataFrame
        The columns in their written order (a NetCDF coordinate ``time`` back as ``t``).
    units : dict of str to str
        The units the file records (none for CSV).

    Raises
    ------
    ExportError
        If the extension is none of :data:`EXTENSIONS` or the file cannot be read.
    """
    import pandas as pd

    file = Path(path)
    by_ext = {ext: fmt for fmt, ext in EXTENSIONS.items()}
    fmt = by_ext.get(file.suffix)
    if fmt is None:
        raise ExportError(f"{str(file)!r}: extension must be one of {list(by_ext)}, "
                          f"got {file.suffix!r}")  # fmt: skip
    try:
        if fmt == "csv":
            return pd.read_csv(file), {}
        if fmt == "parquet":
            frame = pd.read_parquet(file)
            units = dict(frame.attrs.get("units", {}))
            frame.attrs = {}
            return frame, units
        if fmt == "netcdf":
            return _read_netcdf(file)
        return _read_mat(file)
    except ExportError:
        raise
    except Exception as exc:  # each reader raises its own kinds for a damaged file
        raise ExportError(f"{str(file)!r}: cannot be read ({type(exc).__name__}: {exc})") from None


def _read_netcdf(path: Path) -> tuple[pd.DataFrame, dict[str, str]]:
    import pandas as pd
    import xarray as xr

    with xr.open_dataset(path) as ds:
        ds.load()
        names = str(ds.attrs.get("columns", "")).split(",")
        index = next((str(name) for name in ds.coords if name in ds.dims), None)
        columns: dict[str, object] = {}
        units: dict[str, str] = {}
        for name in names:
            key = index if name not in ds.variables and index is not None else name
            var = ds[key]
            columns[name] = var.to_numpy()
            if "units" in var.attrs:
                units[name] = str(var.attrs["units"])
    return pd.DataFrame(columns), units


def _read_mat(path: Path) -> tuple[pd.DataFrame, dict[str, str]]:
    import pandas as pd
    import scipy.io

    data = scipy.io.loadmat(path, simplify_cells=True)
    names = [str(n) for n in np.atleast_1d(data["columns"])]
    columns = {name: np.atleast_1d(data[name]) for name in names}
    units = {str(k): str(v) for k, v in dict(data.get("units", {})).items()}
    return pd.DataFrame(columns), units


def export_campaign(directory: str | Path, fmt: str) -> list[Path]:
    """Write a finished campaign's per-run table and summary beside its Parquet dataset.

    Parameters
    ----------
    directory : str or pathlib.Path
        The campaign directory (``stratoship campaign --out``).
    fmt : {"parquet", "mat"}
        ``parquet`` writes nothing more (the dataset ``runs/`` is the table); ``mat`` writes
        ``runs.mat`` (the verified table, one row per run and law, as
        :meth:`CampaignStore.read_table` orders it) and ``summary.mat`` (``summary.csv``'s
        rows, the column ``controller`` first).

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    ExportError
        If ``fmt`` is not one of :data:`CAMPAIGN_FORMATS`.
    stratoship.campaign.CampaignError
        If the campaign is locked by another command, unfinished or damaged.
    """
    fmt = check_format(fmt, allowed=CAMPAIGN_FORMATS)
    if fmt == "parquet":
        return []
    from stratoship.campaign.lock import CampaignLock
    from stratoship.campaign.report import summarize
    from stratoship.campaign.store import CampaignStore, atomic_write

    root = Path(directory)
    lock = CampaignLock.acquire(root)  # no campaign command rewrites the parts meanwhile
    try:
        store = CampaignStore(root)
        controllers = [str(name) for name in store.read_manifest()["controllers"]]
        table = store.read_table(controllers)
        summary = summarize(table, controllers).reset_index()
        meta = {"controllers": ",".join(controllers)}
        written = []
        for name, frame in (("runs", table), ("summary", summary)):
            path = root / f"{name}{EXTENSIONS['mat']}"
            with atomic_write(path) as tmp:
                write_table(frame, tmp, "mat", attrs=meta)
            written.append(path)
        return written
    finally:
        lock.release()
