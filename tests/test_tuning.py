"""Tests of gain tuning (``stratoship tune``, :mod:`stratoship.tuning`).

The studies tune SMC's sliding-surface slope alpha on the paper's manoeuvre, where the
better region is known: with the paper's reaching gains, a steeper surface settles faster
(the project's 0.05 1/s settles in about 150 s; 0.3 1/s in about 25 s).
"""

from __future__ import annotations

import json
import math
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from stratoship.campaign import DaskLocal
from stratoship.control.registry import law_class, law_names
from stratoship.scenario import Scenario, scenario_preset
from stratoship.simulate import simulate
from stratoship.tuning import (
    OBJECTIVES,
    SearchSpace,
    TuneError,
    TuneSpec,
    parse_range,
    run_tuning,
    validation_seed,
)
from stratoship.tuning.objectives import score
from test_cli import _env, run_cli, run_many

SC = scenario_preset("yang2019")
ALPHA = ["--controller", "smc", "--gains", "alpha", "--shared", "--range", "alpha=0.02:0.5"]


def alpha_spec(trials: int, runs: int = 2, **changes: Any) -> TuneSpec:
    space = SearchSpace.build(SC.law("smc"), gains=["alpha"], shared=True,
                              ranges=[("alpha", 0.02, 0.5)])  # fmt: skip
    return TuneSpec(scenario=SC, space=space, trials=trials, runs=runs, seed=3, **changes)


def slots(frame: pd.DataFrame) -> pd.DataFrame:
    """The completed trials by slot: their gains and values (the deterministic part)."""
    done = frame[frame["state"] == "COMPLETE"].drop(columns=["trial", "seconds"])
    return done.sort_values("slot").reset_index(drop=True)


# ----------------------------------------------------------------- the search space


@pytest.mark.parametrize("name", [n for n in law_names() if n != "none"])
def test_every_law_declares_tunable_gains_whose_ranges_hold_its_defaults(name: str) -> None:
    cls = law_class(name)
    assert cls.tunable, f"{name} declares nothing to tune"
    space = SearchSpace.build(cls())
    point = space.defaults()
    assert point is not None, f"{name}'s defaults lie outside its declared ranges"
    # the defaults rebuilt from the point are the law's defaults
    assert space.build_law(point).to_dict() == cls().to_dict()


def test_space_per_axis_shared_and_ranges() -> None:
    law = SC.law("smc")
    per_axis = SearchSpace.build(law, gains=["rho"])
    assert [d.param for d in per_axis.dimensions] == ["rho.x", "rho.y", "rho.psi"]
    shared = SearchSpace.build(law, gains=["rho"], shared=True)
    assert [d.param for d in shared.dimensions] == ["rho"]
    assert shared.defaults() is None  # (1.5, 3, 12) is no single value
    ranged = SearchSpace.build(law, gains=["alpha"], ranges=[("alpha.psi", 0.1, 0.2)])
    assert [(d.param, d.low, d.high) for d in ranged.dimensions] == [
        ("alpha.x", 1e-3, 1.0), ("alpha.y", 1e-3, 1.0), ("alpha.psi", 0.1, 0.2)
    ]  # fmt: skip
    section = ranged.section({"alpha.x": 0.3, "alpha.y": 0.4, "alpha.psi": 0.15})
    assert section["alpha"] == [0.3, 0.4, 0.15]
    assert section["rho"] == [1.5, 3.0, 12.0]
    # a gain not declared tunable is searched once given a range
    bl = SearchSpace.build(law, gains=["boundary_layer"], ranges=[("boundary_layer", 0.0, 1.0)],
                           log=False)  # fmt: skip
    assert [d.param for d in bl.dimensions] == [f"boundary_layer.{a}" for a in ("x", "y", "psi")]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ranges": [("alpha", 1.0, 1.0)]}, "the range of alpha"),
        ({"ranges": [("alpha", 0.5, 0.1)]}, "the range of alpha"),
        ({"ranges": [("alpha", -1.0, 1.0)]}, "log-scale range of alpha"),
        ({"gains": ["nope"]}, "no gain 'nope'"),
        ({"ranges": [("alpha.z", 0.1, 1.0)]}, "names no axis"),
        ({"gains": ["boundary_layer"]}, "no declared range"),
    ],
)
def test_bad_spaces_name_the_gain(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SearchSpace.build(SC.law("smc"), **kwargs)


def test_a_gain_of_a_nested_table_is_searched_by_its_dotted_name() -> None:
    """fls.gamma_W: the fuzzy approximator's adaptation gain, inside FLS-FTSMC's fls table."""
    law = law_class("fls-ftsmc")()
    space = SearchSpace.build(law, gains=["kappa", "fls.gamma_W"],
                              ranges=[parse_range("fls.gamma_W=1e-4:10")])  # fmt: skip
    assert [d.param for d in space.dimensions] == ["kappa.x", "kappa.y", "kappa.psi",
                                                   "fls.gamma_W"]  # fmt: skip
    point = {"kappa.x": 1.0, "kappa.y": 2.0, "kappa.psi": 3.0, "fls.gamma_W": 0.25}
    tuned = space.build_law(point)
    assert tuned.to_dict()["kappa"] == [1.0, 2.0, 3.0]
    assert tuned.fls.gamma_W == 0.25
    assert tuned.fls.beta_W == law.fls.beta_W  # the rest of the table is the scenario's
    assert space.base["fls"]["gamma_W"] == law.fls.gamma_W  # and the base is not changed
    with pytest.raises(ValueError, match=r"has no gain 'fls\.nope'; its gains: .*fls\.gamma_W"):
        SearchSpace.build(law, gains=["fls.nope"])
    with pytest.raises(ValueError, match="has no declared range"):
        SearchSpace.build(law, gains=["fls.gamma_W"])


def test_parse_range() -> None:
    assert parse_range("alpha.psi=0.01:1") == ("alpha.psi", 0.01, 1.0)
    for bad in ("alpha", "alpha=1", "=1:2", "alpha=a:b"):
        with pytest.raises(ValueError, match="NAME=LOW:HIGH"):
            parse_range(bad)


def test_a_law_with_nothing_to_tune_is_refused() -> None:
    with pytest.raises(ValueError, match="declares no tunable gains"):
        SearchSpace.build(law_class("none")())


# ----------------------------------------------------------------- the objectives


def test_final_error_constraints_by_hand() -> None:
    """The heading counts: a run home in position but turned round violates --max-final-yaw."""
    metrics = {
        "final_e_x": np.array([0.3, 3.0]), "final_e_y": np.array([0.4, 4.0]),
        "final_e_psi": np.array([-0.02, 0.005]), "itae_x": np.ones(2), "itae_y": np.ones(2),
    }  # fmt: skip
    s = score(metrics, np.ones(2, bool), objectives=["itae"], duration=100.0,
              limits={"final_position_error": 1.0, "final_yaw_error": 0.01}, reference=[2.0],
              penalty=1.0)  # fmt: skip
    assert s.violations["final_position_error"] == pytest.approx((0.0 + 4.0) / 2, rel=1e-15)
    assert s.violations["final_yaw_error"] == pytest.approx((1.0 + 0.0) / 2, rel=1e-15)
    assert s.peaks == {"final_position_error": 5.0, "final_yaw_error": 0.02}
    assert s.values[0] == pytest.approx(2.0 + 2.0 * (2.0 + 0.5), rel=1e-15)


def test_score_by_hand() -> None:
    metrics = {
        "settling_time": np.array([10.0, np.nan, 30.0, 5.0]),
        "peak_airspeed": np.array([10.0, 30.0, 25.0, 1e9]),
    }
    ok = np.array([True, True, True, False])  # the last run diverged
    s = score(metrics, ok, objectives=["settling-mean"], duration=100.0,
              limits={"peak_airspeed": 20.0}, reference=[50.0], penalty=2.0)  # fmt: skip
    raw = (10.0 + 100.0 + 30.0) / 3  # never settled: the horizon
    violation = (0.0 + 0.5 + 0.25) / 4  # over the runs; the diverged one counts as failed
    assert s.raw == (pytest.approx(raw, rel=1e-15),)
    assert s.failed == 0.25
    assert s.violations == {"peak_airspeed": pytest.approx(violation, rel=1e-15)}
    assert s.peaks == {"peak_airspeed": 30.0}
    assert s.values[0] == pytest.approx(raw + 50.0 * 2.0 * (0.25 + violation), rel=1e-15)
    p95 = score(metrics, ok, objectives=["settling-p95"], duration=100.0, limits={},
                reference=None, penalty=0.0)  # fmt: skip
    assert p95.values[0] == pytest.approx(np.percentile([10.0, 100.0, 30.0], 95), rel=1e-15)
    every_run_failed = score(metrics, np.zeros(4, bool), objectives=["settling-mean"],
                             duration=100.0, limits={}, reference=[50.0], penalty=2.0)  # fmt: skip
    assert math.isnan(every_run_failed.raw[0])
    assert every_run_failed.values[0] == 50.0 * 3.0


def test_every_objective_reduces_a_real_campaign() -> None:
    batch = simulate(SC, controller="smc", runs=3, seed=1)
    ok = batch.status == 0
    for name in OBJECTIVES:
        s = score(batch.metrics, ok, objectives=[name], duration=SC.duration, limits={},
                  reference=None, penalty=10.0)  # fmt: skip
        assert math.isfinite(s.values[0]), name
        assert s.values[0] > 0.0, name
    assert score(batch.metrics, ok, objectives=["settling-mean"], duration=SC.duration,
                 limits={}, reference=None, penalty=0.0).values[0] == pytest.approx(
        float(np.mean(batch.metrics["settling_time"])), rel=1e-15)  # fmt: skip


# ----------------------------------------------------------------- studies


def test_a_small_study_beats_the_defaults_and_validates(tmp_path: Path) -> None:
    outcome = run_tuning(alpha_spec(trials=6), tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    defaults, best = (
        summary["tuning"]["defaults"]["values"][0],
        summary["tuning"]["best"]["values"][0],
    )
    assert best < 0.5 * defaults  # 0.05 1/s settles in ~150 s; the range reaches ~20 s
    fresh = summary["validation"]
    assert fresh["best"]["values"][0] < fresh["defaults"]["values"][0]
    assert summary["validation_seed"] == validation_seed(3) != 3
    frame = pd.read_csv(tmp_path / "trials.csv")
    assert list(frame["slot"]) == list(range(6))
    assert set(frame["state"]) == {"COMPLETE"}
    # slot 0 is the scenario's own gains, and it scores what the defaults scored
    assert frame.loc[0, "alpha"] == 0.05
    assert frame.loc[0, "value"] == defaults
    assert outcome.evaluated == 6
    for name in ("best.toml", "trials.parquet", "history.png", "importances.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 0, name
    parquet = pd.read_parquet(tmp_path / "trials.parquet")
    for column in ("slot", "alpha", "value", "raw_settling-mean", "failed"):
        assert list(parquet[column]) == list(frame[column]), column


def test_a_study_of_a_nested_gain_writes_it_where_it_belongs(tmp_path: Path) -> None:
    space = SearchSpace.build(SC.law("fls-ftsmc"), gains=["fls.gamma_W"],
                              ranges=[parse_range("fls.gamma_W=0.5:4")])  # fmt: skip
    spec = TuneSpec(scenario=SC, space=space, trials=3, runs=1, seed=5)
    run_tuning(spec, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    best = summary["best_params"]["fls.gamma_W"]
    assert summary["best_gains"] == {"fls.gamma_W": best}
    assert summary["defaults_gains"] == {"fls.gamma_W": 2.0}
    law = Scenario.from_file(tmp_path / "best.toml").law("fls-ftsmc")
    assert law.to_dict()["fls"]["gamma_W"] == best
    assert "`fls.gamma_W`" in (tmp_path / "report.md").read_text()


def test_best_toml_round_trips_through_simulate(tmp_path: Path) -> None:
    r = run_cli(["tune", *ALPHA, "--trials", "5", "--runs", "3", "--seed", "4", "--quiet",
                 "--html", "--out", str(tmp_path / "t")], tmp_path)  # fmt: skip
    assert r.rc == 0, r.explain()
    page = (tmp_path / "t" / "report.html").read_text()
    assert "Tuning smc" in page
    assert page.count("data:image/png;base64,") >= 2  # history and importances, embedded
    summary = json.loads((tmp_path / "t" / "summary.json").read_text())
    best = Scenario.from_file(tmp_path / "t" / "best.toml")
    assert best.controller == "smc"
    assert best.law().to_dict()["alpha"] == summary["best_gains"]["alpha"]
    assert best.to_toml() == Scenario.from_toml(best.to_toml()).to_toml()
    # simulate flies the tuning draws (same seed, same runs): their mean is the objective
    s = run_cli(["simulate", "--scenario", str(tmp_path / "t" / "best.toml"), "--runs", "3",
                 "--seed", "4", "--out", str(tmp_path / "sim")], tmp_path)  # fmt: skip
    assert s.rc == 0, s.explain()
    runs = pd.read_csv(tmp_path / "sim" / "runs.csv")
    assert float(runs["settling_time"].mean()) == pytest.approx(
        summary["tuning"]["best"]["raw"][0], rel=1e-12
    )


def _complete(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=0.05) as con:
            return int(con.execute("select count(*) from trials where state = 'COMPLETE'")
                       .fetchone()[0])  # fmt: skip
    except sqlite3.Error:
        return 0


def test_sigkill_mid_study_then_resume_loses_and_repeats_nothing(tmp_path: Path) -> None:
    args = ["tune", *ALPHA, "--trials", "16", "--runs", "24", "--seed", "5", "--quiet"]
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "stratoship", *args, "--out", str(killed)],
                            cwd=tmp_path, env=_env(), stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + 300
    at_kill = 0
    while time.monotonic() < deadline and proc.poll() is None:
        at_kill = _complete(killed / "study.db")
        if at_kill >= 2:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.005)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the study ended before it could be killed"
    assert 2 <= _complete(killed / "study.db") < 16
    jobs = {"resumed": [*args, "--out", str(killed)],
            "whole": [*args, "--out", str(tmp_path / "whole")]}  # fmt: skip
    for name, r in run_many(jobs, tmp_path).items():
        assert r.rc == 0, f"{name}: {r.explain()}"
    resumed = pd.read_csv(killed / "trials.csv")
    done = resumed[resumed["state"] == "COMPLETE"]
    assert sorted(done["slot"]) == list(range(16))  # every slot once: none lost, none twice
    assert not done["alpha"].duplicated().any()
    assert (resumed.loc[resumed["state"] != "COMPLETE", "interrupted"]).all()
    # and the resumed study is the uninterrupted one, slot for slot
    whole = pd.read_csv(tmp_path / "whole" / "trials.csv")
    pd.testing.assert_frame_equal(
        slots(resumed).drop(columns="interrupted"),
        slots(whole).drop(columns="interrupted"),
        check_dtype=False,
    )  # fmt: skip (failed NaN rows: float)


def test_same_seed_same_trials_in_process_and_on_a_local_cluster(tmp_path: Path) -> None:
    spec = alpha_spec(trials=6, batch=3)
    run_tuning(spec, tmp_path / "here", write=False)
    run_tuning(spec, tmp_path / "dask", executor=DaskLocal(2), write=False)
    from stratoship.tuning.report import trials_frame

    frames = []
    for name in ("here", "dask"):
        import optuna

        study = optuna.load_study(
            study_name="tune", storage=f"sqlite:///{tmp_path / name}/study.db"
        )
        frames.append(slots(trials_frame(study, spec)))
    assert len(frames[0]) == 6
    pd.testing.assert_frame_equal(frames[0], frames[1])


def test_a_multi_objective_study_writes_its_pareto_front(tmp_path: Path) -> None:
    space = SearchSpace.build(SC.law("smc"), gains=["alpha", "gamma"], shared=True)
    spec = TuneSpec(scenario=SC, space=space, trials=8, runs=2, seed=1,
                    objectives=("settling-mean", "effort"), sampler="nsga2")  # fmt: skip
    run_tuning(spec, tmp_path)
    front = pd.read_csv(tmp_path / "pareto.csv")
    trials = pd.read_csv(tmp_path / "trials.csv")
    assert {"value_settling-mean", "value_effort"} <= set(trials.columns)
    a, b = "value_settling-mean", "value_effort"
    for _, p in front.iterrows():  # no trial dominates a front point
        dominated = (
            (trials[a] <= p[a]) & (trials[b] <= p[b]) & ((trials[a] < p[a]) | (trials[b] < p[b]))
        )
        assert not dominated.any()
    others = trials[~trials["slot"].isin(front["slot"])]
    for _, q in others.iterrows():  # and every other trial is dominated by one
        assert ((front[a] <= q[a]) & (front[b] <= q[b])).any()
    assert (tmp_path / "pareto.png").stat().st_size > 0
    best = json.loads((tmp_path / "summary.json").read_text())["best_slot"]
    assert best in set(front["slot"])


def test_cma_es_and_constraints(tmp_path: Path) -> None:
    space = SearchSpace.build(SC.law("smc"), gains=["alpha"], ranges=[("alpha", 0.02, 0.5)])
    spec = TuneSpec(scenario=SC, space=space, trials=6, runs=2, seed=2, sampler="cmaes",
                    limits={"peak_force": 1e5})  # fmt: skip
    run_tuning(spec, tmp_path, write=False)
    import optuna

    from stratoship.tuning.report import trials_frame

    frame = trials_frame(
        optuna.load_study(study_name="tune", storage=f"sqlite:///{tmp_path}/study.db"), spec
    )
    assert (frame["state"] == "COMPLETE").sum() == 6
    # the paper's manoeuvre needs MN: every trial pays the force penalty, by the formula
    ref = frame.loc[0, "raw_settling-mean"]
    expect = frame["raw_settling-mean"] + ref * 10.0 * (
        frame["failed"] + frame["violation_peak_force"]
    )
    assert (frame["violation_peak_force"] > 0).all()
    np.testing.assert_allclose(frame["value"], expect, rtol=1e-12)


# ----------------------------------------------------------------- bad input


def test_bad_tuning_input_exits_2_with_one_line(tmp_path: Path) -> None:
    base = ["tune", "--trials", "2", "--runs", "1", "--quiet"]
    jobs = {
        "unknown law": [*base, "--controller", "nope", "--out", "a"],
        "nothing to tune": [*base, "--controller", "none", "--out", "b"],
        "empty range": [*base, "--range", "alpha=1:1", "--out", "c"],
        "unknown objective": [*base, "--objective", "speed", "--out", "d"],
        "unwritable storage": [*base, "--storage", "sqlite:////proc/no/such/study.db",
                               "--out", "e"],
        "cma-es front": [*base, "--objective", "itae", "--objective", "effort",
                         "--sampler", "cmaes", "--out", "f"],
        "unwritable out": [*base, "--out", "/proc/no/such/dir"],
        "zero trials": ["tune", "--trials", "0", "--out", "g"],
        "bad range text": [*base, "--range", "alpha", "--out", "h"],
        "negative final yaw": [*base, "--max-final-yaw", "-0.01", "--out", "i"],
        "unknown nested gain": [*base, "--controller", "fls-ftsmc", "--gains", "fls.nope",
                                "--out", "j"],
    }  # fmt: skip
    expected = {
        "unknown law": "--controller must be one of",
        "nothing to tune": "declares no tunable gains",
        "empty range": "the range of alpha",
        "unknown objective": "--objective must be one of",
        "unwritable storage": "--storage: cannot open",
        "cma-es front": "cmaes is single-objective",
        "unwritable out": "--out: cannot write",
        "zero trials": "--trials must be an integer >= 1",
        "bad range text": "NAME=LOW:HIGH",
        "negative final yaw": "--max-final-yaw must be > 0, got -0.01",
        "unknown nested gain": "has no gain 'fls.nope'",
    }
    for name, r in run_many(jobs, tmp_path).items():
        assert r.rc == 2, f"{name}: {r.explain()}"
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, f"{name}: {r.explain()}"
        assert expected[name] in lines[0], f"{name}: {r.explain()}"


def test_a_study_made_with_other_settings_is_not_resumed(tmp_path: Path) -> None:
    run_tuning(alpha_spec(trials=2), tmp_path, write=False)
    with pytest.raises(TuneError, match=r"other settings \(differ: runs\)"):
        run_tuning(alpha_spec(trials=2, runs=3), tmp_path, write=False)
