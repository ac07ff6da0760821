"""What the tests share: the paper's manoeuvre, the air at 20 km, the channel columns, and
the comparison of a compiled run with its NumPy reference.

Imported by the test modules as ``from conftest import ...`` (pytest puts tests/ on the
path). One compiled engine serves every test: the core and each law compile once into the
kernel cache (``$NUMBA_CACHE_DIR``), so a law's first test pays its compile and the rest
load it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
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

#: Its command, less the output folder: a batch of 20 (in the lean core, a lane group and
#: a second one padded), whose core compiles while a helper process compiles the law.
FIRST_USE_CMD: Final = [sys.executable, "-m", "stratoship", "simulate", "--controller", "ntsmc",
                        "--runs", "20", "--out"]  # fmt: skip


class FirstUse:
    """The first process of the first-use test, started before any test runs.

    Compiling the engine's core is most of a cold test session (two lane counts, minutes).
    Where the session's own kernel cache is cold (a clean CI checkout), the first-use
    process *is* the session's first use: it runs at once, in that cache, before the tests
    (and before pytest-xdist's workers start), and every test after it loads what it
    compiled. Where the cache is warm (a developer's rerun), it runs in a fresh cache of its
    own, in the background. Its output goes to files in :attr:`out`, so that the test can
    read it in whichever process runs it (:meth:`load`).

    Attributes
    ----------
    env : dict of str to str
        Its environment (the second process of the test uses the same).
    out : pathlib.Path
        A folder for the test's outputs.
    shared : bool
        Whether it compiled into the session's cache.
    """

    def __init__(self, out: Path, env: dict[str, str], shared: bool) -> None:
        self.out = out
        self.env = env
        self.shared = shared

    @classmethod
    def start(cls) -> FirstUse:
        """Start the first process (and wait for it where the cache is the session's)."""
        from stratoship.engine.codegen import core_module

        out = Path(tempfile.mkdtemp(prefix="stratoship-first-use-"))
        env = {k: v for k, v in os.environ.items() if k != "STRATOSHIP_COMPILE_NOTICE"}
        core = Path(str(core_module(16, lean=True).__file__))
        shared = not core.with_suffix(".run_groups_serial.compiled").exists()
        if not shared:
            env["NUMBA_CACHE_DIR"] = str(out / "cache")
            env["STRATOSHIP_CACHE_DIR"] = str(out / "cache" / "kernels")
        (out / "env.json").write_text(json.dumps({"env": env, "shared": shared}))
        script = (
            "import subprocess, sys\n"
            f"r = subprocess.run({[*FIRST_USE_CMD, str(out / 'a')]!r}, capture_output=True, "
            "text=True)\n"
            f"open({str(out / 'stdout')!r}, 'w').write(r.stdout)\n"
            f"open({str(out / 'stderr')!r}, 'w').write(r.stderr)\n"
            f"open({str(out / 'rc')!r}, 'w').write(str(r.returncode))\n"
        )
        proc = subprocess.Popen([sys.executable, "-c", script], env=env)
        if shared:
            # the other cores too, at the same time, for the tests after it: the full ones
            # (wind, actuators) and the lean one for a run alone (the first use has a batch
            # of 20, which is one padded lane group)
            full = [
                subprocess.Popen([sys.executable, "-m", "stratoship.engine.precompile", "smc",
                                  "run_groups_serial", str(L), *extra], env=env,
                                 stderr=subprocess.DEVNULL)
                for L, extra in ((1, ["--full"]), (16, ["--full"]), (1, []))
            ]  # fmt: skip
            for p in [proc, *full]:
                p.wait(timeout=900)
        return cls(out, env, shared)

    @classmethod
    def load(cls, out: Path) -> FirstUse:
        """The first use that :meth:`start` began, from its folder."""
        data = json.loads((out / "env.json").read_text())
        return cls(out, data["env"], data["shared"])

    def first(self) -> subprocess.CompletedProcess[str]:
        """The first process, once it has finished (waits for it, up to 15 minutes)."""
        rc = self.out / "rc"
        deadline = time.monotonic() + 900.0
        while not rc.exists() and time.monotonic() < deadline:
            time.sleep(0.5)
        if not rc.exists():
            raise TimeoutError(f"the first-use process did not finish: {self.out}")
        return subprocess.CompletedProcess(
            FIRST_USE_CMD, int(rc.read_text()), (self.out / "stdout").read_text(),
            (self.out / "stderr").read_text(),
        )  # fmt: skip


#: Where the first use of this session keeps its outputs (set once, by the main process,
#: before any pytest-xdist worker starts: the workers inherit it).
FIRST_USE_DIR: Final = "STRATOSHIP_TEST_FIRST_USE"


def _runs_first_use(config: pytest.Config) -> bool:
    """Whether this invocation may run the first-use test (the whole suite, or its file)."""
    args = [str(a) for a in config.args] or ["tests"]
    return any(Path(a.split("::")[0]).name in ("tests", "test_first_use.py", ".")
               or Path(a.split("::")[0]).resolve() == Path(__file__).parent
               for a in args)  # fmt: skip


def pytest_configure(config: pytest.Config) -> None:
    """In the main process (not a pytest-xdist worker), start the first use (see
    :class:`FirstUse`) when the first-use test may run."""
    if hasattr(config, "workerinput") or FIRST_USE_DIR in os.environ:
        return
    if _runs_first_use(config):
        os.environ[FIRST_USE_DIR] = str(FirstUse.start().out)


@pytest.fixture(scope="session")
def first_use() -> FirstUse:
    """The :class:`FirstUse` of this session (started now if the main process did not)."""
    where = os.environ.get(FIRST_USE_DIR)
    if where is None:
        found = FirstUse.start()
        os.environ[FIRST_USE_DIR] = str(found.out)
        return found
    return FirstUse.load(Path(where))
