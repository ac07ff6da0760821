"""What the tests share: the paper's manoeuvre, the air at 20 km, the channel columns, and
the comparison of a compiled run with its NumPy reference.

Imported by the test modules as ``from conftest import ...`` (pytest puts tests/ on the
path). One compiled engine serves every test: the core and each law compile once into the
kernel cache (``$NUMBA_CACHE_DIR``), so a law's first test pays its compile and the rest
load it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
import pytest

from stratoship.disturbances import yang2019_disturbance
from stratoship.engine import CHANNELS
from stratoship.model.aero import DefaultAero
from stratoship.params import preset

FloatArray = npt.NDArray[np.float64]

# The engine's one-line compile notice (a process compiling a law or lane count the cache
# does not hold yet) would be a line on stderr that the tests of "one line on stderr" do
# not expect; tests/test_first_use.py checks the notice itself.
os.environ["STRATOSHIP_COMPILE_NOTICE"] = "0"

#: Air density at 20 km geometric, US Standard Atmosphere 1976, kg/m^3.
RHO_20KM: Final = 0.08891
#: The paper's Section 4: initial pose (m, m, rad), body velocity (m/s, m/s, rad/s), target.
ETA0: Final = (150.0, 50.0, 0.001)
NU0: Final = (8.0, 3.0, 0.0)
ETA_D: Final = (1800.0, 950.0, 0.86)
#: Column of each logged channel.
COL: Final = {name: i for i, name in enumerate(CHANNELS)}
S_COLS: Final = [COL["s_x"], COL["s_y"], COL["s_psi"]]
#: Earth-frame error axes.
AXES: Final = ("x", "y", "psi")
#: Table 1 as printed, and one airship drawn from it (+-15 %), as the engine tests use.
NOMINAL: Final = preset("table1")
PLANT: Final = NOMINAL.perturbed(np.random.default_rng(2019), 0.15)

#: run_batch / simulate_reference keyword arguments of a short yang2019 run.
YANG2019: Final[dict[str, Any]] = {
    "nominal": NOMINAL,
    "aero": DefaultAero(),
    "disturbance": yang2019_disturbance(),
    "eta0": ETA0,
    "nu0": NU0,
    "eta_d": ETA_D,
    "rho": RHO_20KM,
    "duration": 20.0,
    "dt": 0.01,
}


def first_sign_difference(a: FloatArray, b: FloatArray) -> int:
    """Index of the first sample where sign(s) differs between two runs (or n_rows).

    A switching law amplifies a last-bit difference into a different sign(s), and from
    there the runs part; the comparison of a compiled run with its reference stops there.
    """
    differ = np.any(np.sign(a[:, S_COLS]) != np.sign(b[:, S_COLS]), axis=1)
    return int(np.argmax(differ)) if differ.any() else a.shape[0]


def assert_matches_reference(engine: FloatArray, reference: FloatArray, *, rel: float = 1e-9,
                             min_rows: int = 100) -> int:  # fmt: skip
    """Every channel of ``engine`` within ``rel`` of its range of ``reference``, row by row,
    up to the first sign difference of s (at least ``min_rows`` rows). Returns that row."""
    n = first_sign_difference(engine, reference)
    assert n >= min_rows, f"sign(s) differs from row {n}"
    a, b = engine[:n], reference[:n]
    scale = np.nanmax(np.abs(b), axis=0) + 1e-300
    err = np.nanmax(np.abs(a - b), axis=0) / scale
    worst = int(np.argmax(err))
    assert err.max() <= rel, f"{CHANNELS[worst]}: relative error {err.max():.3g} > {rel}"
    return n


# ----------------------------------------------------------------- the first use, up front

#: The test of a cold first use (tests/test_first_use.py).
FIRST_USE_TEST: Final = (
    "test_first_use.py::test_a_fresh_cache_compiles_once_with_one_notice_then_loads"
)
#: Its command, less the output folder: a batch of 20 (a lane group and four runs alone),
#: so both lane counts compile, the second in a helper process.
FIRST_USE_CMD: Final = [sys.executable, "-m", "stratoship", "simulate", "--controller", "ntsmc",
                        "--runs", "20", "--out"]  # fmt: skip


class FirstUse:
    """The first process of the first-use test, started before any test runs.

    Compiling the engine's core is most of a cold test session (two lane counts, minutes).
    Where the session's own kernel cache is cold (a clean CI checkout), the first-use
    process *is* the session's first use: it runs at once, in that cache, and every test
    after it loads what it compiled, instead of compiling the core again in-process.
    Where the cache is warm (a developer's rerun), it runs in a fresh cache of its own, in
    the background, on a core the (serial) tests leave idle.

    Attributes
    ----------
    env : dict of str to str
        Its environment (the second process of the test uses the same).
    out : pathlib.Path
        A folder for the test's outputs.
    shared : bool
        Whether it compiled into the session's cache.
    """

    def __init__(self) -> None:
        from stratoship.engine.codegen import core_module

        self.out = Path(tempfile.mkdtemp(prefix="stratoship-first-use-"))
        self.env = {k: v for k, v in os.environ.items() if k != "STRATOSHIP_COMPILE_NOTICE"}
        core = Path(str(core_module().__file__))
        markers = [core.with_suffix(f".run_groups_serial-{L}.compiled") for L in (1, 16)]
        self.shared = not any(m.exists() for m in markers)
        if not self.shared:
            self.env["NUMBA_CACHE_DIR"] = str(self.out / "cache")
            self.env["STRATOSHIP_CACHE_DIR"] = str(self.out / "cache" / "kernels")
        self._proc = subprocess.Popen(
            [*FIRST_USE_CMD, str(self.out / "a")], env=self.env, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        self._done: subprocess.CompletedProcess[str] | None = None
        if self.shared:
            self.first()

    def first(self) -> subprocess.CompletedProcess[str]:
        """The first process, once it has finished (waits for it)."""
        if self._done is None:
            out, err = self._proc.communicate(timeout=900)
            self._done = subprocess.CompletedProcess(self._proc.args, self._proc.returncode,
                                                     out, err)  # fmt: skip
        return self._done


_FIRST_USE: list[FirstUse] = []


def pytest_collection_finish(session: pytest.Session) -> None:
    """Start the first-use process if its test was collected (see :class:`FirstUse`)."""
    if any(item.nodeid.endswith(FIRST_USE_TEST) for item in session.items):
        _FIRST_USE.append(FirstUse())


@pytest.fixture(scope="session")
def first_use() -> FirstUse:
    """The :class:`FirstUse` of this session (started now if collection did not)."""
    if not _FIRST_USE:
        _FIRST_USE.append(FirstUse())
    return _FIRST_USE[0]
