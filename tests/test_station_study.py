"""The station-keeping study (``stratoship study station-keeping``) on a tiny run count."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stratoship.scenario import Scenario, scenario_preset
from stratoship.study.station import (
    SUMMARY_COLUMNS,
    run_station_study,
    summarise,
    write_station_study,
)
from test_cli import run_cli, run_many


def test_the_station_presets_are_haps20_on_a_watch_circle_and_round_trip() -> None:
    for name in ("yang2019-physical", "station-calm", "station-windy", "station-ble"):
        sc = scenario_preset(name)
        assert sc.plant_preset == "haps20"
        assert sc.actuators is not None
        assert len(sc.actuators.propellers) == 3
        assert Scenario.from_toml(sc.to_toml()).to_toml() == sc.to_toml()
        if name != "yang2019-physical":
            assert sc.watch_radius == 1000.0
            assert sc.duration == 86400.0
            assert sc.dt == 0.1
    # neutrally buoyant at 20 km: m = rho K
    sc = scenario_preset("station-calm")
    assert sc.params.m == sc.rho * sc.params.K


def test_a_tiny_study_writes_every_file_and_its_numbers_come_from_its_own_table(
    tmp_path: Path,
) -> None:
    out = tmp_path / "st"
    r = run_cli(["study", "station-keeping", "--runs", "2", "--laws", "pid,smc", "--presets",
                 "station-calm,station-windy", "--duration", "60", "--html", "--out", str(out)],
                tmp_path)  # fmt: skip
    assert r.rc == 0, r.explain()
    for name in ("runs.csv", "summary.csv", "summary.md", "excursion_ecdf.png",
                 "energy_vs_excursion.png", "track.png", "report.md", "report.html"):  # fmt: skip
        assert (out / name).stat().st_size > 0, name
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 2 * 2 * 2
    # paired: both laws flew the same airships in each preset
    for _, g in runs.groupby("preset"):
        a, b = (h.sort_values("run") for _, h in g.groupby("law"))
        np.testing.assert_array_equal(a["param_m"].to_numpy(), b["param_m"].to_numpy())
    summary = pd.read_csv(out / "summary.csv")
    again = summarise(runs)
    for name, _, _ in SUMMARY_COLUMNS:
        np.testing.assert_allclose(summary[name], again[name], rtol=1e-15, equal_nan=True)
    # the summary's meaning, by hand for one row
    one = runs[(runs["preset"] == "station-calm") & (runs["law"] == "pid")]
    row = summary[(summary["preset"] == "station-calm") & (summary["law"] == "pid")].iloc[0]
    assert row["within_1km"] == one["within_1km"].mean()
    assert row["max_excursion"] == one["max_excursion"].max()
    assert 0.0 <= row["within_1km"] <= row["within_5km"] <= 1.0
    assert math.isfinite(row["energy_per_day_kwh"])
    assert row["energy_per_day_kwh"] > 0.0
    report = (out / "report.md").read_text()
    assert "## station-calm" in report
    assert "top airspeed of 25 m/s" in report


def test_bad_study_input_exits_2_with_one_line(tmp_path: Path) -> None:
    base = ["study", "station-keeping", "--duration", "10"]
    jobs = {
        "runs": [*base, "--runs", "0", "--out", "a"],
        "law": [*base, "--laws", "nope", "--out", "b"],
        "preset": [*base, "--presets", "nowhere", "--out", "c"],
        "duration": ["study", "station-keeping", "--duration", "-1", "--out", "d"],
    }
    expected = {
        "runs": "--runs must be >= 1",
        "law": "--controller must be one of",
        "preset": "'nowhere' is not a preset",
        "duration": "--duration must be > 0",
    }
    for name, r in run_many(jobs, tmp_path).items():
        assert r.rc == 2, f"{name}: {r.explain()}"
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, f"{name}: {r.explain()}"
        assert expected[name] in lines[0], f"{name}: {r.explain()}"


def test_a_study_flown_in_parts_is_written_as_the_study_flown_at_once(tmp_path: Path) -> None:
    kw = {"runs": 2, "laws": ["pid"], "duration": 30.0, "seed": 3}
    run_station_study(tmp_path / "once", presets=["station-calm", "station-windy"], **kw)
    for name in ("station-calm", "station-windy"):
        run_station_study(tmp_path / name, presets=[name], **kw)
    parts = pd.concat(
        [pd.read_csv(tmp_path / name / "runs.csv") for name in ("station-calm", "station-windy")],
        ignore_index=True,
    )
    write_station_study(tmp_path / "merged", parts, seed=3, duration=30.0)
    for name in ("runs.csv", "summary.csv", "summary.md"):
        assert (tmp_path / "merged" / name).read_text() == (tmp_path / "once" / name).read_text()
    assert (tmp_path / "merged" / "track.png").stat().st_size > 0
    with pytest.raises(ValueError, match="the same runs"):
        write_station_study(tmp_path / "bad", parts.iloc[1:], seed=3, duration=30.0)
    with pytest.raises(ValueError, match=r"needs the columns \['law'\]"):
        write_station_study(tmp_path / "bad", parts.drop(columns=["law"]), seed=3)
    with pytest.raises(ValueError, match="a run is in the table twice"):
        write_station_study(tmp_path / "bad", pd.concat([parts, parts]), seed=3)
    # the command: --merge writes the parts as one, and refuses what is not a study
    calm, windy = (str(tmp_path / name) for name in ("station-calm", "station-windy"))
    merged = tmp_path / "cli-merged"
    jobs = {
        "merge": ["study", "station-keeping", "--merge", f"{calm},{windy}", "--seed", "3",
                  "--duration", "30", "--out", str(merged)],
        "missing": ["study", "station-keeping", "--merge", str(tmp_path / "nowhere"), "--out",
                    str(tmp_path / "m1")],
        "twice": ["study", "station-keeping", "--merge", f"{calm},{calm}", "--seed", "3",
                  "--out", str(tmp_path / "m2")],
    }  # fmt: skip
    results = run_many(jobs, tmp_path)
    assert results["merge"].rc == 0, results["merge"].explain()
    for name in ("runs.csv", "summary.csv", "summary.md"):
        assert (merged / name).read_text() == (tmp_path / "once" / name).read_text()
    for job, words in (("missing", "has no runs.csv"), ("twice", "a run is in the table twice")):
        r = results[job]
        assert r.rc == 2, f"{job}: {r.explain()}"
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, f"{job}: {r.explain()}"
        assert words in lines[0], f"{job}: {r.explain()}"
    assert not (tmp_path / "m1").exists()
    assert not (tmp_path / "m2").exists()
