"""The fast CSV writer writes pandas' bytes (stratoship.csv_io)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stratoship.csv_io import write_columns, write_csv


def _pandas(frame: pd.DataFrame, path: Path) -> bytes:
    frame.to_csv(path, index=False, float_format="%.17g")
    return path.read_bytes()


@pytest.mark.parametrize("case", ["finite", "nan", "text", "extremes"])
def test_the_fast_writer_writes_what_pandas_writes(tmp_path: Path, case: str) -> None:
    rng = np.random.default_rng(3)
    data = rng.standard_normal((400, 6)) * 10.0 ** rng.integers(-300, 300, (400, 6))
    if case == "extremes":
        data[:5] = [[0.0, -0.0, 1.0, 150.0, 5e-324, 1.7976931348623157e308]] * 5
    frame = pd.DataFrame(data, columns=["t", "x", "y", "psi", "u", "v"])
    if case == "nan":
        frame.iloc[200:, 1:] = np.nan  # a run that stopped: pandas writes empty fields
    if case == "text":
        frame.insert(1, "controller", "smc")
    write_csv(frame, tmp_path / "fast.csv")
    assert (tmp_path / "fast.csv").read_bytes() == _pandas(frame, tmp_path / "pandas.csv")


def _pandas_columns(columns: dict[str, object], path: Path) -> bytes:
    pd.DataFrame(columns).to_csv(path, index=False, float_format="%.17g")
    return path.read_bytes()


@pytest.mark.parametrize("case", ["finite", "mixed", "nan-and-inf", "quoted-text", "empty"])
def test_columns_are_written_as_pandas_writes_them(tmp_path: Path, case: str) -> None:
    rng = np.random.default_rng(5)
    n = 0 if case == "empty" else 50
    floats = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    columns: dict[str, object] = {"t": np.arange(n) * 0.1, "x": floats}
    if case != "finite":
        columns = {
            "run": np.arange(n, dtype=np.int64) * 7 - 3,
            "controller": ["fls-ftsmc"] * n,
            "status": ["ok" if i % 3 else "diverged" for i in range(n)],
            **columns,
        }
    if case == "nan-and-inf" and n:
        floats[[1, 5, 9]] = [np.nan, np.inf, -np.inf]
        floats[[2, 3]] = [0.0, -0.0]
    if case == "quoted-text" and n:
        columns["status"] = ["a, b", 'say "hi"', *["ok"] * (n - 2)]  # pandas quotes these
    write_columns(columns, tmp_path / "fast.csv")
    assert (tmp_path / "fast.csv").read_bytes() == _pandas_columns(columns, tmp_path / "p.csv")


def test_writing_columns_does_not_import_pandas(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from pathlib import Path\n"
        "from stratoship.csv_io import write_columns\n"
        "write_columns({'run': np.arange(3), 'status': ['ok'] * 3, 'x': np.array([1.0, "
        "np.nan, 2.5])}, Path(sys.argv[1]))\n"
        "print('pandas' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "t.csv")],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert out.stdout.strip() == "False"
    assert (tmp_path / "t.csv").read_text() == "run,status,x\n0,ok,1\n1,ok,\n2,ok,2.5\n"


def test_a_frame_of_another_type_goes_through_pandas(tmp_path: Path) -> None:
    frame = pd.DataFrame(
        {"ok": [True, False], "when": pd.to_datetime(["2026-01-01", "2026-01-02"])}
    )
    write_csv(frame, tmp_path / "fast.csv")
    assert (tmp_path / "fast.csv").read_bytes() == _pandas(frame, tmp_path / "pandas.csv")
