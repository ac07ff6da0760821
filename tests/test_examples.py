"""The examples run as a newcomer runs them (short horizons here) and print what they say."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(script: str, *args: str) -> str:
    env = dict(os.environ)
    env.setdefault(
        "NUMBA_CACHE_DIR", str(Path(tempfile.gettempdir()) / "stratoship-test-numba-cache")
    )
    env["MPLBACKEND"] = "Agg"
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True,
                          text=True, env=env, timeout=300, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_one_run_example(tmp_path: Path) -> None:
    out = _run("one_run.py", "--duration", "20", "--controller", "ntsmc", "--out", str(tmp_path))
    assert "ntsmc on yang2019: ok" in out
    assert "trajectory: 2001 rows" in out
    assert (tmp_path / "ntsmc.png").stat().st_size > 10_000


def test_campaign_example(tmp_path: Path) -> None:
    out = _run("campaign.py", "--runs", "6", "--duration", "20", "--out", str(tmp_path))
    assert "simulated 12 runs" in out
    table = pd.read_parquet(tmp_path / "runs")
    assert sorted(table["controller"].unique()) == ["fls-ftsmc", "smc"]
    assert table["x_G"].nunique() == 1  # fixed
    assert table["x_d"].nunique() == 6  # the target is dispersed
