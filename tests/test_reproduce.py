"""The reproduction study of Yang (2019): files, numbers read back, figures and the CLI."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from golden import ADDED
from stratoship.control.registry import BUILTIN_LAWS, law_class
from stratoship.engine import CHANNELS, METRIC_NAMES, Status
from stratoship.engine.config import STATION_METRICS, WIND_METRICS
from stratoship.metrics import DERIVED_NAMES, derived, from_trajectory
from stratoship.scenario import Scenario, scenario_preset
from stratoship.study import yang2019
from stratoship.study.compare import MONTE_CARLO_NAMES, monte_carlo_summary, plot_laws
from stratoship.study.yang2019 import (
    ALL_LAWS_RUN0,
    LAWS,
    decay_rates,
    fls_approximation,
    reproduce,
    switching_rates,
)

RUNS = 20
#: The metrics of the study's tables: the paper has no wind.
STILL_AIR = [name for name in METRIC_NAMES if name not in WIND_METRICS + STATION_METRICS]
#: The files of the all-laws comparison, written after every other one.
ALL_LAWS_FILES = ("all_laws.csv", "all_laws.md", "all_laws.png")
EXPECTED = {
    "scenario.toml",
    *(f"trajectory_{law}.csv" for law in LAWS),
    *(f"metrics_{law}.json" for law in LAWS),
    "fig4.png",
    "fig4_acceleration.png",
    "fig5.png",
    "fig5_acceleration.png",
    "fig_ntsmc.png",
    "comparison.png",
    "comparison.csv",
    "comparison.md",
    "robustness_runs.csv",
    "robustness.csv",
    "robustness.md",
    "sensitivity.csv",
    "sensitivity.md",
    "report.md",
    *ALL_LAWS_FILES,
}

#: sha256 of the files that the code of commit 2db8554 (before the all-laws comparison and
#: the split of the claims) wrote with ``reproduce(scenario_preset("yang2019"), seed=0,
#: runs=RUNS)``; ``report.md`` without its ``- Software:`` line (the package's version).
#: The figures (they hang on matplotlib's rendering) and ``scenario.toml`` (it lists the
#: gains of every registered law, so it grows with the registry) are left out: the
#: all-laws step keeps them as the study wrote them (the test after the next). Written on a
#: CPU where numpy's array power is the C library's, as the predictions now are everywhere
#: (tests/golden.py, "The CPU": a machine with numpy's AVX-512 power wrote other last bits
#: in comparison.csv, metrics_ntsmc.json, robustness_runs.csv and sensitivity.csv).
GOLDEN_2DB8554: dict[str, str] = {
    "comparison.csv": "d8a632805c61f738bcb3085a04c9bfb6aff01be9e5ea4b64d335cbe537f8fd28",
    "comparison.md": "5137668ba3f2aaeb6b029e54e24bee84995c31de8e0e5fed7a2833ef17b5b15e",
    "metrics_fls-ftsmc.json": "b743499ce0db9cc2e12644e502b2c69838b83e1f95a2c589fc94374c37e0297b",
    "metrics_ntsmc.json": "406ca7ca54410877409b0ab4a7de4918dd76e63719be61d21b840cecc9b5e378",
    "metrics_smc.json": "0bf70cec880b2ad37c6fb42d33e2fe6a9a3c4ac637406a8fd1a22038b27eeab4",
    "report.md": "aaf1cc3a7177e49468efdf35e637c47feabe0e207cead5dc8983197048d3f1a0",
    "robustness.csv": "ddaa0c49513fae47747fdebba72e6a077ba0edbd67ed880e05cc4f3577bcb41d",
    "robustness.md": "a7cfd19b1bc71b050df3b797f3aff9f6d5108abcf01d4af6d037e9e00315561f",
    "robustness_runs.csv": "fe036b1bd998dd317a22f6e5a8604b1f9f1a452722f7167246ad3292b3a39057",
    "sensitivity.csv": "874b84dafa2840b9c13fda1af97b9fa7cebe5bbada80f15254d376753a0bd964",
    "sensitivity.md": "30fb23263f03db41c831ff5dc9f610e5675c10fa469d9473224f5e808d566285",
    "trajectory_fls-ftsmc.csv": "d41cb983f1c83e37a023d5a4607c17e7c3d6dc7eb51328a51f04c5346f0ad216",
    "trajectory_ntsmc.csv": "c991501c793aed7bf995cf69fc69165fc59de98f85eb499258ee32ebe9197209",
    "trajectory_smc.csv": "3c4f0b27c8ebfdf5fe86e14e34e4251a9d5403bb1b85787633eb5aca29e328d5",
}


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return scenario_preset("yang2019")


@pytest.fixture(scope="module")
def study_run(
    tmp_path_factory: pytest.TempPathFactory, scenario: Scenario
) -> tuple[Path, list[Path], dict[str, bytes]]:
    """The study with ``RUNS`` runs, and every file as it was before the all-laws step."""
    out = tmp_path_factory.mktemp("yang2019")
    before: dict[str, bytes] = {}
    all_laws = yang2019._all_laws

    def snapshot(*args: Any, **kwargs: Any) -> Any:
        before.update({p.name: p.read_bytes() for p in out.iterdir()})
        return all_laws(*args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(yang2019, "_all_laws", snapshot)
        paths = reproduce(scenario, out=out, seed=0, runs=RUNS)
    return out, paths, before


@pytest.fixture(scope="module")
def study(study_run: tuple[Path, list[Path], dict[str, bytes]]) -> tuple[Path, list[Path]]:
    out, paths, _ = study_run
    return out, paths


def _compared() -> list[str]:
    """The laws the all-laws table must show: the built-in ones but ``none`` (the study's
    scenario has no plugins; a plugin another test loaded is not the scenario's)."""
    return [name for name in BUILTIN_LAWS if name != "none"]


def _all_laws_table(path: Path) -> tuple[list[str], dict[str, dict[str, str]]]:
    """The header and ``{law: {metric: cell}}`` of all_laws.csv."""
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        body = list(reader)
    laws = header[3:]
    return header, {law: {row[0]: row[3 + i] for row in body} for i, law in enumerate(laws)}


def _table(path: Path) -> dict[str, dict[str, float]]:
    """``{law: {metric: value}}`` of comparison.csv / robustness.csv."""
    out: dict[str, dict[str, float]] = {law: {} for law in LAWS}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            for law in LAWS:
                out[law][row["metric"]] = float(row[law])
    return out


def _read_csv(path: Path) -> pd.DataFrame:
    if int(pd.__version__.split(".")[0]) < 3:  # pandas 3 parses round-trip by default
        return pd.read_csv(path, float_precision="round_trip")
    return pd.read_csv(path)


def _close(a: float, b: float, rel: float = 1e-9) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-300)


def test_every_file_is_written_and_returned(study: tuple[Path, list[Path]]) -> None:
    out, paths = study
    assert {p.name for p in paths} == EXPECTED
    assert len(paths) == len(EXPECTED)
    assert [p.name for p in paths[-4:]] == ["report.md", *ALL_LAWS_FILES]
    for p in paths:
        assert p.parent == out
        assert p.is_file(), p
        assert p.stat().st_size > 0, p


def test_scenario_file_reads_back(study: tuple[Path, list[Path]], scenario: Scenario) -> None:
    out, _ = study
    back = Scenario.from_file(out / "scenario.toml")
    assert back.to_dict() == scenario.to_dict()


def test_trajectories_have_every_channel(
    study: tuple[Path, list[Path]], scenario: Scenario
) -> None:
    out, _ = study
    for law in LAWS:
        frame = _read_csv(out / f"trajectory_{law}.csv")
        assert list(frame.columns) == ["t", *CHANNELS]
        assert len(frame) == scenario.n_steps + 1
        assert np.all(np.isfinite(frame.to_numpy()))


def test_comparison_recomputed_from_saved_trajectories(
    study: tuple[Path, list[Path]], scenario: Scenario
) -> None:
    out, _ = study
    table = _table(out / "comparison.csv")
    for law in LAWS:
        frame = _read_csv(out / f"trajectory_{law}.csv")
        t = frame["t"].to_numpy()
        data = frame[list(CHANNELS)].to_numpy()
        metrics = from_trajectory(t, data, tolerances=scenario.tolerances)
        extra = derived(metrics, scenario.law(law), tolerances=scenario.tolerances)
        for name in STILL_AIR:
            assert _close(table[law][name], metrics[name]), (law, name)
        for name in DERIVED_NAMES:
            assert _close(table[law][name], float(np.asarray(extra[name]))), (law, name)
        for name, value in {**switching_rates(t, data), **decay_rates(t, data)}.items():
            assert _close(table[law][name], value), (law, name)
        if law == "fls-ftsmc":
            for name, value in fls_approximation(t, data).items():
                assert _close(table[law][name], value), (law, name)


def test_comparison_agrees_with_the_engine_metrics(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    table = _table(out / "comparison.csv")
    for law in LAWS:
        record = json.loads((out / f"metrics_{law}.json").read_text())
        assert record["status"] == "ok"
        for name in STILL_AIR:
            online = math.nan if record[name] is None else float(record[name])
            assert _close(table[law][name], online, rel=1e-9), (law, name)


def test_report_quotes_the_measured_numbers(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    report = (out / "report.md").read_text()
    table = _table(out / "comparison.csv")
    robust = _table(out / "robustness.csv")
    for law in LAWS:
        assert f"{table[law]['settling_time']:.2f} s" in report, law
    for law in ("smc", "fls-ftsmc"):
        assert f"{robust[law]['settling_median']:.2f} s" in report, law
    for word in ("holds", "Decisions in force", "seed", "stratoship 0.", "alpha"):
        assert word in report
    claim_rows = [line for line in report.splitlines() if line.startswith("| ") and "**" in line]
    assert len(claim_rows) >= 10
    for row in claim_rows:
        assert any(f"**{v}**" in row for v in ("holds", "partly", "does not hold")), row
    for image in ("fig4.png", "fig5.png", "comparison.png"):
        assert f"]({image})" in report


def test_robustness_recomputed_from_the_runs(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    runs = _read_csv(out / "robustness_runs.csv")
    summary = _table(out / "robustness.csv")
    table = _table(out / "comparison.csv")
    for law in LAWS:
        sub = runs[runs["controller"] == law]
        assert len(sub) == RUNS
        assert summary[law]["runs"] == RUNS
        settle = sub["settling_time"].to_numpy()
        settled = (sub["status"] == "ok").to_numpy() & np.isfinite(settle)
        assert _close(summary[law]["success_rate"], float(np.mean(settled)))
        assert _close(summary[law]["settling_median"], float(np.median(settle[settled])))
        assert _close(
            summary[law]["chatter_tau_u_median"], float(np.median(sub["chatter_tau_u"].to_numpy()))
        )
        # run 0 of the campaign is the airship of the trajectories
        run0 = sub[sub["run"] == 0].iloc[0]
        assert _close(float(run0["settling_time"]), table[law]["settling_time"])


def test_sensitivity_baseline_is_the_study(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    rows = _read_csv(out / "sensitivity.csv")
    table = _table(out / "comparison.csv")
    base = rows[rows["baseline"] == "yes"]
    assert sorted(base["law"]) == ["fls-ftsmc", "smc"]
    for _, row in base.iterrows():
        for name in ("settling_time", "peak_speed", "chatter_tau_u"):
            assert _close(float(row[name]), table[row["law"]][name]), (row["law"], name)
    assert set(rows["status"]) <= {"ok", "diverged", "non_finite"}


def test_figures_are_valid_images(study: tuple[Path, list[Path]]) -> None:
    _, paths = study
    for p in paths:
        if p.suffix == ".png":
            image = mpimg.imread(p)
            assert image.ndim == 3, p
            assert image.shape[0] > 100, p
            assert image.shape[1] > 100, p
            assert image.shape[2] in (3, 4), p


def test_markdown_tables_have_one_column_per_law(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    for name in ("comparison.md", "robustness.md"):
        header = next(
            line for line in (out / name).read_text().splitlines() if line.startswith("| metric")
        )
        assert header.count("|") == 2 + len(LAWS) + 1


# ----------------------------------------------------------------- every registered law


def test_the_all_laws_step_leaves_every_earlier_file_as_it_was(
    study_run: tuple[Path, list[Path], dict[str, bytes]],
) -> None:
    out, _, before = study_run
    assert set(before) == EXPECTED - set(ALL_LAWS_FILES)
    for name, data in before.items():
        now = (out / name).read_bytes()
        if name == "report.md":  # one section appended, nothing before it touched
            assert now.startswith(data)
            assert now[len(data) :].startswith(b"\n## Every registered law on the same manoeuvre\n")
            assert data.endswith(b"(comparison.png)\n")
        else:
            assert now == data, name


def _golden_digest(path: Path) -> str:
    """The file's digest without what was added since 2db8554 (tests/golden.py's
    ``ADDED``: the wind's channels and metrics): their CSV columns dropped, their JSON keys
    dropped and the rest written as the study writes it, so the other bytes must be equal."""
    data = path.read_bytes()
    if path.suffix == ".csv":
        lines = data.decode("utf-8").splitlines()
        header = lines[0].split(",")
        keep = [i for i, name in enumerate(header) if name not in ADDED]
        if len(keep) < len(header):
            rows = (line.split(",") for line in lines)
            data = ("\n".join(",".join(r[i] for i in keep) for r in rows) + "\n").encode()
    if path.suffix == ".json":
        record = json.loads(data)
        if ADDED & set(record):
            kept = {k: v for k, v in record.items() if k not in ADDED}
            data = (json.dumps(kept, indent=2, allow_nan=False) + "\n").encode()
    if path.name == "report.md":
        text = data.decode("utf-8").split("\n## Every registered law")[0]
        data = "".join(
            line for line in text.splitlines(keepends=True) if not line.startswith("- Software:")
        ).encode("utf-8")
    return hashlib.sha256(data).hexdigest()


def test_the_earlier_files_equal_those_of_2db8554(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    assert GOLDEN_2DB8554, "no stored hashes"
    differ = sorted(
        name for name, digest in GOLDEN_2DB8554.items() if _golden_digest(out / name) != digest
    )
    assert not differ, f"files that changed since 2db8554: {differ}"


def test_all_laws_table_has_one_column_per_registered_law(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    laws = _compared()
    assert "none" not in laws
    assert set(LAWS) <= set(laws)
    header, table = _all_laws_table(out / "all_laws.csv")
    assert header == ["metric", "unit", "description", *laws]
    assert list(table[laws[0]]) == ["status", *ALL_LAWS_RUN0, *MONTE_CARLO_NAMES]
    labels = " | ".join(law_class(law).label() for law in laws)
    md = (out / "all_laws.md").read_text().splitlines()
    heads = [line for line in md if line.startswith("| metric")]
    assert heads == [f"| metric | unit | {labels} |"] * 2
    rows = [line for line in md if line.startswith("| `")]
    assert len(rows) == 1 + len(ALL_LAWS_RUN0) + len(MONTE_CARLO_NAMES)
    assert all(row.count("|") == 3 + len(laws) for row in rows)


def test_all_laws_values_are_finite_where_they_should_be(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    _, table = _all_laws_table(out / "all_laws.csv")
    labels = {status.label for status in Status}
    for law, cells in table.items():
        assert cells["status"] in labels, law
        v = {name: float(cells[name]) for name in (*ALL_LAWS_RUN0, *MONTE_CARLO_NAMES)}
        if cells["status"] == Status.OK.label:
            for name in ALL_LAWS_RUN0:
                if name != "reach_time":  # a law without a surface may never reach one
                    assert math.isfinite(v[name]), (law, name)
            for name in ("peak_speed", "peak_tau_u", "peak_tau_v", "peak_tau_r", "effort_force"):
                assert v[name] > 0.0, (law, name)
            assert v["final_position_error"] >= 0.0
        assert v["runs"] == RUNS
        for name in ("completed", "success_rate", "settled_fraction"):
            assert 0.0 <= v[name] <= 1.0, (law, name)
        assert v["success_rate"] <= v["completed"]
        assert v["settled_fraction"] <= v["completed"]
        if v["success_rate"] > 0.0:
            assert 0.0 < v["settling_median"] <= v["settling_p95"], law
        else:
            assert math.isnan(v["settling_median"])
        assert math.isfinite(v["peak_speed_median"])
        assert v["peak_speed_median"] > 0.0
        if law in BUILTIN_LAWS:  # the package's laws fly this manoeuvre with their gains
            assert cells["status"] == Status.OK.label, law
            assert math.isfinite(v["settling_time"]), law
            assert v["settled_fraction"] == 1.0, law


def test_all_laws_repeats_the_tables_of_the_paper_laws(study: tuple[Path, list[Path]]) -> None:
    out, _ = study
    _, table = _all_laws_table(out / "all_laws.csv")
    comparison = _table(out / "comparison.csv")
    robust = _table(out / "robustness.csv")
    for law in LAWS:
        assert table[law]["status"] == "ok"
        for name in ALL_LAWS_RUN0:  # both from the saved trajectory, the same functions
            assert _close(float(table[law][name]), comparison[law][name], rel=0.0), (law, name)
        for name in ("completed", "success_rate", "settling_median", "settling_p95"):
            assert _close(float(table[law][name]), robust[law][name], rel=0.0), (law, name)
        assert _close(float(table[law]["peak_speed_median"]), robust[law]["peak_speed_median"])


def test_all_laws_in_the_report(study: tuple[Path, list[Path]], scenario: Scenario) -> None:
    out, _ = study
    report = (out / "report.md").read_text()
    section = report.split("\n## Every registered law on the same manoeuvre\n")[1]
    assert "![all_laws.png](all_laws.png)" in section
    assert "`all_laws.md`" in section
    assert "`all_laws.csv`" in section
    assert "project's default gains" in section
    assert "not tuned to this manoeuvre" in section
    for law in _compared():
        assert law_class(law).label() in section, law
    md = (out / "all_laws.md").read_text().splitlines()
    assert "\n".join(md[2:]) in section  # the table, as written
    assert "all_laws" not in report.split("\n## Every registered law")[0]


def test_monte_carlo_summary_counts_each_kind_of_run() -> None:
    nan = math.nan
    frame = pd.DataFrame(
        {
            "status": ["ok", "ok", "ok", "diverged"],
            "settling_time": [10.0, 20.0, nan, nan],
            "final_position_error": [0.5, 1.0, 5.0, nan],  # 1.0 m is not < 1 m
            "final_e_psi": [-0.005, 0.0, 0.0, nan],
            "peak_speed": [30.0, 40.0, 50.0, nan],
        }
    )
    out = monte_carlo_summary(frame)
    assert list(out) == list(MONTE_CARLO_NAMES)
    assert out["runs"] == 4.0
    assert out["completed"] == 0.75
    assert out["success_rate"] == 0.5
    assert out["settled_fraction"] == 0.25
    assert out["settling_median"] == 15.0
    assert out["settling_p95"] == pytest.approx(19.5)
    assert out["peak_speed_median"] == 40.0
    none_settled = monte_carlo_summary(frame.iloc[2:])
    assert none_settled["success_rate"] == 0.0
    assert math.isnan(none_settled["settling_median"])
    assert math.isnan(none_settled["settling_p95"])


def test_plot_laws_rejects_mismatched_inputs() -> None:
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="at least one law"):
        plot_laws({}, {})
    with pytest.raises(ValueError, match="peak_speed"):
        plot_laws({"SMC": (t, t + 1.0)}, {"PID": 3.0})
    fig = plot_laws({"SMC": (t, t + 1.0)}, {"SMC": 3.0}, peak_speed_median={"SMC": 2.0})
    assert len(fig.axes) == 2
    assert fig.axes[0].get_yscale() == "log"


def test_bad_arguments_are_rejected(tmp_path: Path, scenario: Scenario) -> None:
    with pytest.raises(ValueError, match="runs"):
        reproduce(scenario, out=tmp_path, runs=0)
    with pytest.raises(ValueError, match="seed"):
        reproduce(scenario, out=tmp_path, seed=-1)


# ----------------------------------------------------------------- the analyses


def _frame(t: np.ndarray, **columns: np.ndarray) -> np.ndarray:
    data = np.zeros((t.shape[0], len(CHANNELS)))
    for name, values in columns.items():
        data[:, CHANNELS.index(name)] = values
    return data


def test_decay_rates_tell_exponential_from_finite_time() -> None:
    t = np.arange(0.0, 400.0, 0.01)
    expo = 1000.0 * np.exp(-0.05 * t)
    # e_dot = -(lam e)^(q/p), q/p = 3/5: e^(2/5) = e0^(2/5) - (2/5) lam^(3/5) t
    lam, k = 2.0, 0.4
    finite = np.maximum(1000.0**k - k * lam ** (3 / 5) * t, 0.0) ** (1 / k)
    r_exp = decay_rates(t, _frame(t, e_x=expo, e_y=expo))
    r_fin = decay_rates(t, _frame(t, e_x=finite, e_y=finite))
    assert r_exp["decay_ratio_x"] == pytest.approx(1.0, rel=1e-3)
    assert r_exp["decay_rate_10_1_x"] == pytest.approx(0.05, rel=1e-3)
    assert r_fin["decay_ratio_x"] == pytest.approx(10**0.4, rel=1e-2)


def test_decay_rates_nan_when_a_level_is_never_reached() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    rates = decay_rates(t, _frame(t, e_x=np.full(t.shape, 50.0), e_y=np.full(t.shape, 500.0)))
    assert math.isnan(rates["decay_ratio_x"])
    assert math.isnan(rates["decay_rate_100_10_y"])


def test_switching_rate_counts_sign_changes_after_reaching() -> None:
    t = np.arange(0.0, 10.01, 0.01)
    s = np.where(t < 5.0, -1.0, np.where(np.arange(t.shape[0]) % 2 == 0, 1.0, -1.0))
    rates = switching_rates(t, _frame(t, s_x=s, s_y=np.full(t.shape, -1.0), s_psi=s))
    assert rates["switch_rate_x"] == pytest.approx(100.0, rel=2e-3)
    assert math.isnan(rates["switch_rate_y"])


def test_fls_approximation_of_a_perfect_estimate() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    f = np.sin(t)
    data = _frame(t, f_x=f, f_hat_x=f, f_y=f, f_hat_y=0.5 * f, f_psi=f, f_hat_psi=-f)
    out = fls_approximation(t, data)
    assert out["fls_corr_x"] == pytest.approx(1.0)
    assert out["fls_nrmse_x"] == pytest.approx(0.0, abs=1e-12)
    assert out["fls_corr_y"] == pytest.approx(1.0)
    assert out["fls_nrmse_y"] == pytest.approx(0.5)
    assert out["fls_corr_psi"] == pytest.approx(-1.0)


# ----------------------------------------------------------------- the command line


def test_cli_reproduce(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    proc = subprocess.run(
        [sys.executable, "-m", "stratoship", "reproduce", "--out", str(out), "--runs", "10"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    printed = {Path(line).name for line in proc.stdout.splitlines() if line.strip()}
    assert printed == EXPECTED
    assert (out / "report.md").stat().st_size > 0
