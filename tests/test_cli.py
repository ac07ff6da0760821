"""Tests of the ``stratoship`` command line, run as a user runs it: a subprocess.

The contract:

- ``stratoship simulate [--scenario NAME|FILE.toml] [--controller smc|ntsmc|fls-ftsmc|none]
  [--runs N] [--seed S] [--nominal] [--out DIR]`` writes ``DIR/trajectory.csv`` (run 0, one
  row per controller sample from t = 0 to the end), ``DIR/metrics.json`` (run 0) and, for
  N > 1, ``DIR/runs.csv`` (one row per run); member i draws from the seed's i-th spawned
  stream, so it is the same in any batch size.
- ``stratoship scenario show NAME`` prints TOML that ``--scenario FILE.toml`` takes back
  unchanged.
- Bad input exits with status 2 and one line on stderr naming the field and the value;
  no traceback, nothing written.

Every subprocess costs an interpreter start and the package import (~0.5 s; ~2 s with a
simulation), so the runs of a group are started together, in a module-scoped fixture,
and the tests check their results.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

from stratoship.params import PARAM_NAMES, PRESETS
from stratoship.scenario import Scenario, scenario_preset
from stratoship.simulate import draw_plants

SHORT = 20.0  # s: the horizon of the simulations here (2001 samples at dt = 0.01 s)
CHANNELS_REQUIRED = (
    "t", "x", "y", "psi", "u", "v", "r",
    "tau_u", "tau_v", "tau_r",
    "a_x", "a_y", "a_psi",
    "s_x", "s_y", "s_psi",
)  # fmt: skip


# ----------------------------------------------------------------- running the command


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault(
        "NUMBA_CACHE_DIR", str(Path(tempfile.gettempdir()) / "stratoship-test-numba-cache")
    )
    env["CI"] = "true"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@dataclass(frozen=True)
class Run:
    """A finished ``stratoship`` process."""

    args: tuple[str, ...]
    rc: int
    stdout: str
    stderr: str

    def explain(self) -> str:
        return (
            f"stratoship {' '.join(self.args)} -> rc {self.rc}\n"
            f"--- stdout\n{self.stdout[-3000:]}\n--- stderr\n{self.stderr[-3000:]}"
        )


def run_cli(args: Sequence[str], cwd: Path) -> Run:
    """Run ``python -m stratoship ARGS`` in ``cwd``."""
    proc = subprocess.run(
        [sys.executable, "-m", "stratoship", *args],
        cwd=cwd,
        env=_env(),
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    return Run(tuple(args), proc.returncode, proc.stdout, proc.stderr)


def run_many(jobs: Mapping[str, Sequence[str]], cwd: Path) -> dict[str, Run]:
    """Run several commands at once (they are independent); results by job name."""
    workers = max(2, min(len(jobs), (os.cpu_count() or 2) + 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {name: pool.submit(run_cli, args, cwd) for name, args in jobs.items()}
        return {name: f.result() for name, f in futures.items()}


def _short_dict(name: str = "yang2019") -> dict[str, Any]:
    data = scenario_preset(name).to_dict()
    data["simulation"]["duration"] = SHORT
    return data


def _write_toml(path: Path, data: Mapping[str, Any]) -> Path:
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _columns(path: Path) -> dict[str, np.ndarray]:
    header, rows = _read_csv(path)
    return {
        name: np.array([float(r[j]) if r[j] != "" else math.nan for r in rows])
        for j, name in enumerate(header)
        if name not in ("controller", "status")
    }


# ----------------------------------------------------------------- bad input


_DEL = object()


def _mutated(path: str, value: Any) -> dict[str, Any]:
    data = copy.deepcopy(_short_dict())
    *parents, last = path.split("/")
    node = data
    for key in parents:
        node = node[key]
    if value is _DEL:
        del node[last]
    else:
        node[last] = value
    return data


@dataclass(frozen=True)
class Bad:
    """A bad-input case: the arguments, and what the one-line message must show."""

    args: tuple[str, ...]  # "{file}": the case's scenario file
    field: str  # the field the message names (a regex if it starts with "\\b")
    value: str  # the offending value as the message shows it
    file: Any = None  # the case's file: (path, value) changed in the short scenario, or text


SIM = ("simulate", "--scenario", "{file}")


def _in_file(path: str, value: Any, field: str, shown: str) -> Bad:
    return Bad(SIM, field, shown, (path, value))


BAD: dict[str, Bad] = {
    # the scenario file
    "unknown-key": _in_file("plant/mass", 1.5, "plant.mass", "1.5"),
    "wrong-type": _in_file("simulation/duration", "20", "simulation.duration", "'20'"),
    "wrong-length": _in_file("initial/eta", [150.0, 50.0], "initial.eta", "[150.0, 50.0]"),
    "negative-mass": _in_file("plant/m", -3.0, "plant.m", "got -3.0"),
    "p-even": _in_file("controller/fls-ftsmc/p", 4, r"\bp\b", "got 4"),
    "p/q-above-2": _in_file("controller/ntsmc/p", 7, r"\bp\b", "p=7"),
    "eta0-nan": _in_file("initial/eta", [math.nan, 50.0, 0.001], "initial.eta", "[nan, 50.0"),
    "dt-zero": _in_file("simulation/dt", 0.0, "simulation.dt", "got 0.0"),
    "dt-negative": _in_file("simulation/dt", -0.01, "simulation.dt", "got -0.01"),
    "unknown-preset": _in_file("plant/preset", "table2", "plant.preset", "'table2'"),
    "unknown-controller-in-file": _in_file("controller/name", "mpc", "controller.name", "'mpc'"),
    "malformed-file": Bad(SIM, "case.toml", "malformed TOML", "name = \n"),
    # the command line
    "unknown-scenario": Bad(("simulate", "--scenario", "yang2020"), "scenario", "'yang2020'"),
    "unknown-controller": Bad(("simulate", "--controller", "mpc"), "--controller", "'mpc'"),
    "missing-file": Bad(("simulate", "--scenario", "nowhere.toml"), "scenario", "nowhere.toml"),
    "missing-file-show": Bad(("scenario", "show", "nowhere.toml"), "scenario", "nowhere.toml"),
    "runs-zero": Bad(("simulate", "--runs", "0"), "--runs", "got 0"),
    "runs-not-integer": Bad(("simulate", "--runs", "abc"), "--runs", "abc"),
    "seed-negative": Bad(("simulate", "--seed", "-1"), "--seed", "got -1"),
    "unknown-option": Bad(("simulate", "--bogus"), "--bogus", "--bogus"),
    "unknown-command": Bad(("simulat",), "simulat", "simulat"),
    "missing-argument": Bad(("scenario", "show"), "name", "name"),
    # a valid scenario file, given as the output directory too
    "out-is-a-file": Bad((*SIM, "--out", "{file}"), "--out", "case.toml", ("name", "out")),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Run, Path]]:
    """Every bad-input case, run at once: the process and the case's directory."""
    root = tmp_path_factory.mktemp("bad")
    jobs: dict[str, list[str]] = {}
    dirs: dict[str, Path] = {}
    for case, bad in BAD.items():
        d = root / re.sub(r"[^\w-]", "_", case)
        d.mkdir()
        file = d / "case.toml"
        if isinstance(bad.file, tuple):
            _write_toml(file, _mutated(*bad.file))
        elif isinstance(bad.file, str):
            file.write_text(bad.file, encoding="utf-8")
        args = [a.replace("{file}", str(file)) for a in bad.args]
        if args[0] == "simulate" and "--out" not in args:
            args += ["--out", str(d / "out")]
        jobs[case] = args
        dirs[case] = d
    runs = run_many(jobs, cwd=root)
    return {case: (runs[case], dirs[case]) for case in BAD}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input(case: str, bad_runs: dict[str, tuple[Run, Path]]) -> None:
    run, d = bad_runs[case]
    bad = BAD[case]
    assert run.rc == 2, run.explain()
    assert "Traceback" not in run.stderr + run.stdout, run.explain()
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.explain()
    (line,) = lines
    assert line.startswith("stratoship: error: "), run.explain()
    assert line.removeprefix("stratoship: error: ").strip(), run.explain()
    if bad.field.startswith("\\b"):
        assert re.search(bad.field, line), run.explain()
    else:
        assert bad.field in line, run.explain()
    assert bad.value in line, run.explain()
    assert run.stdout == "", run.explain()
    assert not (d / "out").exists(), "bad input must write nothing"


def test_no_arguments_prints_help(tmp_path: Path) -> None:
    run = run_cli([], tmp_path)
    assert run.rc == 0, run.explain()
    assert "Traceback" not in run.stderr, run.explain()
    assert "simulate" in run.stdout + run.stderr, run.explain()


# ----------------------------------------------------------------- scenario show


@pytest.fixture(scope="module")
def shows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Run, Run]]:
    """``scenario show NAME``, written to a file, then ``scenario show FILE``."""
    root = tmp_path_factory.mktemp("show")
    names = ("yang2019", "yang2019-plausible")
    first = run_many({n: ["scenario", "show", n] for n in names}, cwd=root)
    for n in names:
        assert first[n].rc == 0, first[n].explain()
        (root / f"{n}.toml").write_text(first[n].stdout, encoding="utf-8")
    second = run_many({n: ["scenario", "show", str(root / f"{n}.toml")] for n in names}, root)
    return {n: (first[n], second[n]) for n in names}


@pytest.mark.parametrize("name", ["yang2019", "yang2019-plausible"])
def test_scenario_show_round_trip(name: str, shows: dict[str, tuple[Run, Run]]) -> None:
    first, second = shows[name]
    assert first.rc == 0, first.explain()
    assert second.rc == 0, second.explain()
    assert first.stderr == second.stderr == ""
    assert second.stdout == first.stdout  # identical text
    sc = scenario_preset(name)
    assert first.stdout == sc.to_toml()
    assert Scenario.from_toml(first.stdout) == sc


# ----------------------------------------------------------------- simulate


@pytest.fixture(scope="module")
def sims(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Run, Path]]:
    """The simulations, run at once: the process and its output directory."""
    root = tmp_path_factory.mktemp("sim")
    short = _write_toml(root / "short.toml", _short_dict())
    jobs = {
        "runs3": ["--runs", "3", "--seed", "1"],
        "runs5": ["--runs", "5", "--seed", "1"],
        "none-nominal": ["--controller", "none", "--nominal", "--runs", "2"],
    }
    cmds = {
        name: ["simulate", "--scenario", str(short), *args, "--out", str(root / name)]
        for name, args in jobs.items()
    }
    cmds["default"] = ["simulate", "--out", str(root / "default")]  # yang2019, 300 s, seed 0
    # One first, so that a cold numba cache is compiled once, not by every process at once.
    first = "runs3"
    runs = run_many({first: cmds[first]}, cwd=root)
    runs.update(run_many({k: v for k, v in cmds.items() if k != first}, cwd=root))
    return {name: (runs[name], root / name) for name in cmds}


def _ok(sims: dict[str, tuple[Run, Path]], name: str) -> Path:
    run, out = sims[name]
    assert run.rc == 0, run.explain()
    assert "Traceback" not in run.stderr, run.explain()
    return out


def test_trajectory_csv(sims: dict[str, tuple[Run, Path]]) -> None:
    out = _ok(sims, "runs3")
    header, rows = _read_csv(out / "trajectory.csv")
    assert header[0] == "t"
    assert set(CHANNELS_REQUIRED) <= set(header)
    assert len(header) == len(set(header))
    assert len(rows) == 2001  # one row per controller sample, 0 to 20 s at 0.01 s
    cols = _columns(out / "trajectory.csv")
    t = cols["t"]
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(SHORT, abs=1e-9)
    np.testing.assert_allclose(t, np.arange(2001) * 0.01, rtol=0, atol=1e-9)
    for name in CHANNELS_REQUIRED:
        assert np.all(np.isfinite(cols[name])), name
    sc = scenario_preset("yang2019")
    assert [cols[c][0] for c in ("x", "y", "psi")] == list(sc.eta0)
    assert [cols[c][0] for c in ("u", "v", "r")] == list(sc.nu0)


def test_metrics_json(sims: dict[str, tuple[Run, Path]]) -> None:
    out = _ok(sims, "runs3")
    record = json.loads((out / "metrics.json").read_text())
    assert record["status"] == "ok"
    assert record["run"] == 0
    assert record["steps"] == 2000
    assert record["controller"] == "fls-ftsmc"
    for key in ("settling_time", "final_e_x", "iae_x"):
        assert key in record
    # Run 0 draws from the first spawned stream of SeedSequence(1).
    expected = draw_plants(scenario_preset("yang2019"), runs=1, seed=1)[0]
    assert [record[f"param_{n}"] for n in PARAM_NAMES] == expected.tolist()


def test_default_scenario_is_yang2019_over_300_s(sims: dict[str, tuple[Run, Path]]) -> None:
    out = _ok(sims, "default")
    run, _ = sims["default"]
    assert "yang2019" in run.stdout
    header, rows = _read_csv(out / "trajectory.csv")
    assert header[0] == "t"
    assert len(rows) == 30001
    assert float(rows[0][0]) == 0.0
    assert float(rows[-1][0]) == pytest.approx(300.0, abs=1e-9)
    record = json.loads((out / "metrics.json").read_text())
    assert record["status"] == "ok"
    assert record["steps"] == 30000
    assert record["controller"] == "fls-ftsmc"  # the scenario's law
    # The default seed is 0, and differs from seed 1.
    plants = draw_plants(scenario_preset("yang2019"), runs=1, seed=0)
    assert [record[f"param_{n}"] for n in PARAM_NAMES] == plants[0].tolist()
    seed1 = draw_plants(scenario_preset("yang2019"), runs=1, seed=1)
    assert not np.array_equal(plants, seed1)
    assert not (out / "runs.csv").exists()  # N = 1


def test_runs_csv(sims: dict[str, tuple[Run, Path]]) -> None:
    out = _ok(sims, "runs3")
    header, rows = _read_csv(out / "runs.csv")
    assert len(rows) == 3
    assert {"run", "status", "settling_time", "final_e_x"} <= set(header)
    assert {f"param_{n}" for n in PARAM_NAMES} <= set(header)
    col = {name: j for j, name in enumerate(header)}
    assert [r[col["run"]] for r in rows] == ["0", "1", "2"]
    assert [r[col["status"]] for r in rows] == ["ok"] * 3
    # The runs drew different airships.
    assert len({r[col["param_m"]] for r in rows}) == 3


def test_run_i_is_the_same_in_any_batch(sims: dict[str, tuple[Run, Path]]) -> None:
    header3, rows3 = _read_csv(_ok(sims, "runs3") / "runs.csv")
    header5, rows5 = _read_csv(_ok(sims, "runs5") / "runs.csv")
    assert header3 == header5
    assert len(rows5) == 5
    for i in range(3):
        assert rows3[i] == rows5[i], f"run {i}"  # bitwise: %.17g strings
    # And run i's airship is stream i of the seed, whatever the batch size.
    col = {name: j for j, name in enumerate(header5)}
    plants = draw_plants(scenario_preset("yang2019"), runs=5, seed=1)
    for i in range(5):
        got = [float(rows5[i][col[f"param_{n}"]]) for n in PARAM_NAMES]
        assert got == plants[i].tolist()


def test_run_0_row_matches_metrics_json(sims: dict[str, tuple[Run, Path]]) -> None:
    out = _ok(sims, "runs3")
    record = json.loads((out / "metrics.json").read_text())
    header, rows = _read_csv(out / "runs.csv")
    row = dict(zip(header, rows[0], strict=True))
    assert set(row) == set(record)
    for key, value in record.items():
        text = row[key]
        if isinstance(value, str):
            assert text == value, key
        elif value is None:  # a non-finite metric: null in JSON, empty (NaN) in the CSV
            assert text == "" or math.isnan(float(text)), key
        else:
            assert float(text) == value, key  # exact: both written with 17 digits


def test_nominal_and_no_control(sims: dict[str, tuple[Run, Path]]) -> None:
    out = _ok(sims, "none-nominal")
    table1 = PRESETS["table1"]
    # --nominal: every run is the preset airship.
    header, rows = _read_csv(out / "runs.csv")
    col = {name: j for j, name in enumerate(header)}
    assert len(rows) == 2
    for row in rows:
        assert [float(row[col[f"param_{n}"]]) for n in PARAM_NAMES] == table1.to_array().tolist()
    record = json.loads((out / "metrics.json").read_text())
    assert [record[f"param_{n}"] for n in PARAM_NAMES] == table1.to_array().tolist()
    # --controller none: zero force throughout.
    assert record["controller"] == "none"
    cols = _columns(out / "trajectory.csv")
    assert len(cols["t"]) == 2001
    for name in ("tau_u", "tau_v", "tau_r"):
        assert np.all(cols[name] == 0.0), name


def test_the_console_script_exits_with_mains_status_the_heap_frozen(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import gc

    from stratoship import cli

    monkeypatch.setattr(cli, "main", lambda: 3)
    gc.collect()
    before = gc.get_freeze_count()
    try:
        with pytest.raises(SystemExit) as exc:
            cli.console()
        assert exc.value.code == 3
        assert gc.get_freeze_count() > before  # the teardown will not walk the heap
    finally:
        gc.unfreeze()
