"""The reproduction study of Yang (2019): files, numbers read back, figures and the CLI."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from stratoship.engine import CHANNELS, METRIC_NAMES
from stratoship.metrics import DERIVED_NAMES, derived, from_trajectory
from stratoship.scenario import Scenario, scenario_preset
from stratoship.study.yang2019 import (
    LAWS,
    decay_rates,
    fls_approximation,
    reproduce,
    switching_rates,
)

RUNS = 20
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
}


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return scenario_preset("yang2019")


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory, scenario: Scenario) -> tuple[Path, list[Path]]:
    out = tmp_path_factory.mktemp("yang2019")
    paths = reproduce(scenario, out=out, seed=0, runs=RUNS)
    return out, paths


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
        for name in METRIC_NAMES:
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
        for name in METRIC_NAMES:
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
