"""A study's outputs: every trial, the best gains as a scenario, validation, figures, report.

``OUT/`` receives ``trials.csv`` and ``trials.parquet`` (one row per trial, interrupted
ones included and flagged), ``best.toml`` (the scenario with the best gains, loadable by
``simulate``), ``summary.json`` (the defaults and the best gains on the tuning draws and on
fresh validation draws), ``pareto.csv`` in a multi-objective study, the figures
``history.png``, ``importances.png`` and ``pareto.png``, and ``report.md``.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from stratoship.tuning.objectives import CONSTRAINTS, OBJECTIVES, TrialScore
from stratoship.tuning.space import gain_value
from stratoship.tuning.study import (
    Runner,
    TuneOutcome,
    TuneSpec,
    score_evaluation,
    validation_seed,
)

__all__ = ["best_trial", "trials_frame", "write_outputs"]


def _value_columns(spec: TuneSpec) -> list[str]:
    return ["value"] if not spec.multi else [f"value_{o}" for o in spec.objectives]


def trials_frame(study: Any, spec: TuneSpec) -> pd.DataFrame:
    """Every trial of the study as a table, in slot order (trials.csv).

    Columns: ``slot``, ``trial`` (Optuna's number), ``state``, ``interrupted``, the searched
    parameters, ``value`` (or ``value_<objective>``: the penalised objectives),
    ``raw_<objective>``, ``failed`` (fraction of runs), ``violation_<c>`` and ``worst_<c>``
    per constraint, ``rejected`` (the law's message) and ``seconds`` (wall time).
    """
    rows = []
    for t in study.get_trials(deepcopy=False):
        a = t.user_attrs
        row: dict[str, Any] = {
            "slot": a.get("slot", -1),
            "trial": t.number,
            "state": t.state.name,
            "interrupted": bool(a.get("interrupted", False)),
        }
        for d in spec.space.dimensions:
            row[d.param] = t.params.get(d.param, math.nan)
        values = t.values if t.values is not None else [math.nan] * len(spec.objectives)
        row.update(zip(_value_columns(spec), values, strict=True))
        raw = a.get("raw", [math.nan] * len(spec.objectives))
        row.update({f"raw_{o}": r for o, r in zip(spec.objectives, raw, strict=True)})
        row["failed"] = a.get("failed", math.nan)
        for c in sorted(spec.limits):
            row[f"violation_{c}"] = a.get("violations", {}).get(c, math.nan)
            row[f"worst_{c}"] = a.get("peaks", {}).get(c, math.nan)
        row["rejected"] = a.get("rejected", "")
        row["seconds"] = a.get("seconds", math.nan)
        rows.append(row)
    frame = pd.DataFrame(rows)
    return frame.sort_values(["slot", "trial"], kind="stable").reset_index(drop=True)


def best_trial(study: Any, spec: TuneSpec) -> Any:
    """The best trial; in a multi-objective study, the Pareto trial nearest the utopia point.

    Each objective is scaled to [0, 1] over the front; the chosen trial minimises the
    Euclidean norm of its scaled objectives (the "knee"), ties to the lowest slot.
    """
    if not spec.multi:
        return study.best_trial
    front = sorted(study.best_trials, key=lambda t: t.user_attrs.get("slot", t.number))
    values = np.array([t.values for t in front], dtype=np.float64)
    lo, hi = values.min(axis=0), values.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    norm = np.linalg.norm((values - lo) / span, axis=1)
    return front[int(np.argmin(norm))]


def _validate(
    spec: TuneSpec, runner: Runner, sections: Sequence[Mapping[str, Any]],
    reference: Sequence[float],
) -> list[TrialScore]:  # fmt: skip
    seed = validation_seed(spec.seed)
    runs = spec.validate_runs or spec.runs
    out: dict[int, TrialScore] = {}
    for i, ev in runner.map(sections, seed=seed, runs=runs):
        out[i] = score_evaluation(spec, ev, reference)
    return [out[i] for i in range(len(sections))]


def write_outputs(outcome: TuneOutcome, spec: TuneSpec, out: Path, runner: Runner) -> list[Path]:
    """Write every output of a finished study into ``out``; the paths written.

    Parameters
    ----------
    outcome : TuneOutcome
    spec : TuneSpec
    out : pathlib.Path
    runner : Runner
        Where the validation campaigns run (the study's executor).
    """
    study = outcome.study
    frame = trials_frame(study, spec)
    paths = {"trials.csv": out / "trials.csv", "trials.parquet": out / "trials.parquet"}
    frame.to_csv(paths["trials.csv"], index=False, float_format="%.17g")
    frame.to_parquet(paths["trials.parquet"], index=False)

    best = best_trial(study, spec)
    best_section = spec.space.section(best.params)
    sc = spec.scenario
    law = spec.space.build_law(best.params)
    tuned = sc.with_changes(controller=spec.space.law, laws={**sc.laws, spec.space.law: law},
                            description=f"{sc.description} Gains of {spec.space.law} tuned by "
                            f"stratoship tune ({', '.join(spec.objectives)}).")  # fmt: skip
    paths["best.toml"] = out / "best.toml"
    paths["best.toml"].write_text(tuned.to_toml())

    reference = [float(v) for v in study.user_attrs["defaults"]["reference"]]
    val_defaults, val_best = _validate(spec, runner, [dict(spec.space.base), best_section],
                                       reference)  # fmt: skip
    summary = {
        "controller": spec.space.law,
        "scenario": sc.name,
        "objectives": list(spec.objectives),
        "storage": outcome.storage,
        "trials": int((frame["state"] == "COMPLETE").sum()),
        "runs": spec.runs,
        "seed": spec.seed,
        "validation_seed": validation_seed(spec.seed),
        "validation_runs": spec.validate_runs or spec.runs,
        "best_slot": int(best.user_attrs["slot"]),
        "best_params": dict(best.params),
        "best_gains": {d.gain: gain_value(best_section, d.gain) for d in spec.space.dimensions},
        "defaults_gains": {
            d.gain: gain_value(spec.space.base, d.gain) for d in spec.space.dimensions
        },
        "tuning": {"defaults": _record(outcome.defaults), "best": _attrs_record(best)},
        "validation": {"defaults": _record(val_defaults), "best": _record(val_best)},
    }
    paths["summary.json"] = out / "summary.json"
    paths["summary.json"].write_text(json.dumps(_json_safe(summary), indent=2) + "\n")
    if spec.multi:
        front = sorted(study.best_trials, key=lambda t: t.user_attrs["slot"])
        slots = {t.user_attrs["slot"] for t in front}
        paths["pareto.csv"] = out / "pareto.csv"
        complete = frame[frame["state"] == "COMPLETE"]
        on_front = complete[complete["slot"].isin(slots)]
        params = [d.param for d in spec.space.dimensions]
        on_front.drop_duplicates(subset=params).to_csv(paths["pareto.csv"], index=False,
                                                       float_format="%.17g")  # fmt: skip
    paths.update(_figures(study, spec, frame, out, outcome.defaults))
    paths["report.md"] = out / "report.md"
    paths["report.md"].write_text(_report(spec, summary, frame, paths))
    return list(paths.values())


def _record(s: TrialScore) -> dict[str, Any]:
    return {"values": list(s.values), "raw": list(s.raw), "failed": s.failed,
            "violations": s.violations, "peaks": s.peaks}  # fmt: skip


def _attrs_record(t: Any) -> dict[str, Any]:
    a = t.user_attrs
    return {"values": list(t.values), "raw": a["raw"], "failed": a["failed"],
            "violations": a["violations"], "peaks": a["peaks"]}  # fmt: skip


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, np.generic):
        return _json_safe(x.item())
    return x


# ----------------------------------------------------------------- figures


def _figures(
    study: Any, spec: TuneSpec, frame: pd.DataFrame, out: Path, defaults: TrialScore
) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    paths: dict[str, Path] = {}
    done = frame[frame["state"] == "COMPLETE"].sort_values("slot")
    cols = _value_columns(spec)

    fig, axes = plt.subplots(len(cols), 1, figsize=(7, 3.2 * len(cols)), squeeze=False)
    for ax, col, name, ref in zip(axes[:, 0], cols, spec.objectives, defaults.values, strict=True):
        obj = OBJECTIVES[name]
        ax.plot(done["slot"], done[col], "o", ms=4, label="trial")
        if not spec.multi:
            ax.plot(done["slot"], np.minimum.accumulate(done[col].to_numpy()), "-",
                    label="best so far")  # fmt: skip
        ax.axhline(ref, ls="--", color="0.4", label="scenario's gains")
        ax.set_xlabel("trial (slot)")
        ax.set_ylabel(f"{name} ({obj.unit})")
        if done[col].gt(0).all():
            ax.set_yscale("log")
        ax.legend(fontsize=8)
    axes[0, 0].set_title(f"Optimisation history: {spec.space.law} on {spec.scenario.name}")
    fig.tight_layout()
    paths["history.png"] = out / "history.png"
    fig.savefig(paths["history.png"], dpi=120)
    plt.close(fig)

    importances = _importances(study, spec)
    fig, ax = plt.subplots(figsize=(7, 0.5 + 0.45 * max(1, len(importances))))
    names = list(importances)[::-1]
    ax.barh(names, [importances[n] for n in names])
    ax.set_xlabel("importance (PED-ANOVA, first objective)")
    ax.set_xlim(0, 1)
    ax.set_title("Parameter importances")
    fig.tight_layout()
    paths["importances.png"] = out / "importances.png"
    fig.savefig(paths["importances.png"], dpi=120)
    plt.close(fig)

    if spec.multi:
        a, b = cols[0], cols[1]
        front = {t.user_attrs["slot"] for t in study.best_trials}
        on = done["slot"].isin(front)
        fig, ax = plt.subplots(figsize=(6.5, 5))
        ax.plot(done.loc[~on, a], done.loc[~on, b], "o", color="0.7", ms=4, label="dominated")
        pts = done[on].sort_values(a)
        ax.plot(pts[a], pts[b], "o-", color="C3", ms=5, label="Pareto front")
        ax.plot(defaults.values[0], defaults.values[1], "k*", ms=10, label="scenario's gains")
        ax.set_xlabel(f"{spec.objectives[0]} ({OBJECTIVES[spec.objectives[0]].unit})")
        ax.set_ylabel(f"{spec.objectives[1]} ({OBJECTIVES[spec.objectives[1]].unit})")
        for axis, col in (("x", a), ("y", b)):
            if done[col].gt(0).all() and done[col].max() > 20 * done[col].min():
                getattr(ax, f"set_{axis}scale")("log")
        ax.set_title(f"Pareto front: {spec.space.law}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths["pareto.png"] = out / "pareto.png"
        fig.savefig(paths["pareto.png"], dpi=120)
        plt.close(fig)
    return paths


def _importances(study: Any, spec: TuneSpec) -> dict[str, float]:
    """PED-ANOVA importances of the first objective (one parameter: 1.0).

    PED-ANOVA (Watanabe et al., IJCAI 2023; Optuna's ``PedAnovaImportanceEvaluator``): how
    much each parameter's distribution among the best 10 % of the trials differs from its
    distribution over all of them. It needs no model fit (fANOVA would need scikit-learn).
    """
    params = [d.param for d in spec.space.dimensions]
    if len(params) == 1:
        return {params[0]: 1.0}
    from optuna.importance import PedAnovaImportanceEvaluator, get_param_importances

    try:
        with warnings.catch_warnings():  # "importances to achieve low target values": yes
            warnings.simplefilter("ignore", UserWarning)
            return dict(get_param_importances(
                study, evaluator=PedAnovaImportanceEvaluator(),
                target=(lambda t: t.values[0]) if spec.multi else None,
            ))  # fmt: skip
    except (ValueError, RuntimeError):  # too few trials
        return dict.fromkeys(params, math.nan)


# ----------------------------------------------------------------- report


def _fmt(x: Any) -> str:
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    if isinstance(x, float):
        return "n/a" if not math.isfinite(x) else f"{x:.4g}"
    return str(x)


def _report(
    spec: TuneSpec, summary: Mapping[str, Any], frame: pd.DataFrame, paths: Mapping[str, Path]
) -> str:
    law = spec.space.law
    lines = [
        f"# Tuning {law} on {spec.scenario.name}",
        "",
        f"{summary['trials']} trials of {spec.runs} paired airships each (seed {spec.seed}; "
        f"the same draws for every trial), sampler `{spec.sampler}`, generations of "
        f"{spec.batch}; objective{'s' if spec.multi else ''} "
        + ", ".join(f"`{o}` ({OBJECTIVES[o].description}, {OBJECTIVES[o].unit})"
                    for o in spec.objectives)
        + f"; penalty weight P = {spec.penalty:g}"
        + ("".join(f", {CONSTRAINTS[c].option} {v:g} {CONSTRAINTS[c].unit}"
                   for c, v in sorted(spec.limits.items())))
        + ".",
        "",
        "## The searched gains",
        "",
        "| parameter | range | scale | scenario's value | best |",
        "|---|---|---|---|---|",
    ]  # fmt: skip
    best = summary["best_params"]
    base = spec.space.base
    for d in spec.space.dimensions:
        value = gain_value(base, d.gain)
        value = value if d.axis is None else value[d.axis]
        scale = "log" if d.log else "linear"
        lines.append(f"| `{d.param}` | [{d.low:.4g}, {d.high:.4g}] | {scale} | "
                     f"{_fmt(value)} | {_fmt(best[d.param])} |")  # fmt: skip
    lines += [
        "",
        "## Tuning draws and fresh draws",
        "",
        f"The best gains (slot {summary['best_slot']}) and the scenario's gains, on the tuning "
        f"draws and on {summary['validation_runs']} fresh airships (validation seed "
        f"{summary['validation_seed']}, a stream independent of the tuning draws). A best "
        "value much lower on the tuning draws than on fresh ones is over-fitting.",
        "",
        "| gains | draws | " + " | ".join(f"{o} ({OBJECTIVES[o].unit})" for o in spec.objectives)
        + " | penalised | failed runs |",
        "|---|---|" + "---|" * len(spec.objectives) + "---|---|",
    ]  # fmt: skip
    for who in ("defaults", "best"):
        for draws in ("tuning", "validation"):
            r = summary[draws][who]
            label = "scenario's" if who == "defaults" else "best"
            lines.append(f"| {label} | {draws} | " + " | ".join(_fmt(v) for v in r["raw"])
                         + f" | {_fmt(r['values'])} | {r['failed']:.0%} |")  # fmt: skip
    lines += ["", "## Figures", ""]
    for name, caption in (("history.png", "Optimisation history."),
                          ("importances.png", "Parameter importances."),
                          ("pareto.png", "Pareto front.")):  # fmt: skip
        if name in paths:
            lines += [f"![{caption}]({name})", "", caption, ""]
    lines += [
        "## Files",
        "",
        "`best.toml` (the scenario with the best gains: `stratoship simulate --scenario "
        "best.toml`), `trials.csv` / `trials.parquet` (every trial), `summary.json`"
        + (", `pareto.csv`" if spec.multi else "")
        + f"; the study itself in `{summary['storage']}` (run the same command again to "
        "continue it, with a larger `--trials` to go further).",
        "",
    ]
    return "\n".join(lines)
