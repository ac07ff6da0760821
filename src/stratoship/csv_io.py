"""Writing tables as CSV quickly, with pandas' exact bytes, and without importing pandas.

``DataFrame.to_csv(index=False, float_format="%.17g")`` formats each value through several
Python calls (about 1 s for the 30,001 x 31 values of a 300 s trajectory, a third of a warm
``stratoship simulate``), and importing pandas for it took another 0.3 s.
:func:`write_columns` writes the same text from plain columns: a table of finite floats
in compiled code (:func:`stratoship.float_text.format_table`: 0.13 s for that trajectory,
against 0.43-0.57 s with one ``%`` operation per row), a table of floats (a NaN is pandas'
empty field), integers and plain text field by field. Anything else (a text that would
need quoting, another type) goes through pandas. :func:`write_csv` does the same for a
DataFrame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from stratoship.float_text import format_table

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["write_columns", "write_csv"]

_FLOAT = "%.17g"
_SPECIAL = (",", '"', "\r", "\n")  # what makes pandas (the csv module) quote a field


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Write ``frame`` as ``frame.to_csv(path, index=False, float_format="%.17g")`` does.

    Parameters
    ----------
    frame : pandas.DataFrame
    path : pathlib.Path
    """
    names = list(frame.columns)
    unique = len(set(names)) == len(names) and all(isinstance(name, str) for name in names)
    if not (unique and _write_plain({name: frame[name].to_numpy() for name in names}, path)):
        frame.to_csv(path, index=False, float_format=_FLOAT)


def write_columns(columns: Mapping[str, Sequence[Any] | np.ndarray], path: Path) -> None:
    """Write a table given as columns, with the bytes of pandas'
    ``DataFrame(columns).to_csv(path, index=False, float_format="%.17g")``.

    Parameters
    ----------
    columns : mapping of str to 1-D array or sequence, each of length n_rows
        The columns in order: floats, integers or text.
    path : pathlib.Path
    """
    if not _write_plain(columns, path):
        import pandas as pd

        pd.DataFrame(dict(columns)).to_csv(path, index=False, float_format=_FLOAT)


def _write_plain(columns: Mapping[str, Sequence[Any] | np.ndarray], path: Path) -> bool:
    """Write the columns without pandas if they are plain (floats, integers, text that
    needs no quotes, every column 1-D of one length); False, writing nothing, if not."""
    names = list(columns)
    arrays = [np.asarray(values) for values in columns.values()]
    rows = arrays[0].shape[0] if arrays and arrays[0].ndim == 1 else -1
    plain = (
        len(names) > 0
        and all(_plain(name) for name in names)
        and all(a.ndim == 1 and a.shape[0] == rows for a in arrays)
    )
    if not plain:
        return False
    if all(a.dtype == np.float64 for a in arrays):
        values = np.column_stack(arrays)
        if bool(np.all(np.isfinite(values))):
            body = format_table(values)  # compiled, the same bytes
            if body is None:  # one % per row
                row = ",".join([_FLOAT] * len(names))
                body = "".join([row % tuple(r) + "\n" for r in values.tolist()]).encode()
            path.write_bytes(",".join(names).encode("utf-8") + b"\n" + body)
            return True
    fields = [_fields(a) for a in arrays]
    if any(f is None for f in fields):
        return False
    lines = [",".join(names)]
    lines += [",".join(row) for row in zip(*fields, strict=True)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return True


def _plain(text: object) -> bool:
    """A header or text field that pandas writes as it is (no quotes)."""
    return isinstance(text, str) and text != "" and not any(c in text for c in _SPECIAL)


def _fields(values: np.ndarray) -> list[str] | None:
    """One column's fields as pandas writes them, or None where this cannot tell."""
    kind = values.dtype.kind
    if values.dtype == np.float64:
        return ["" if x != x else _FLOAT % x for x in values.tolist()]  # NaN: empty
    if kind in "iu":
        return [str(x) for x in values.tolist()]
    if kind in "UO":
        items = values.tolist()
        if all(_plain(item) for item in items):
            return items  # type: ignore[no-any-return]
    return None
