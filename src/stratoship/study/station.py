"""The station-keeping study: does this law keep this airship on station, at what energy?

``stratoship study station-keeping --out DIR`` flies every law over the station presets
(``station-calm``, ``station-windy``, ``station-ble``: the physical ``haps20`` airship and
its propellers, 24 h within a 1 km watch circle) as paired Monte Carlo campaigns: in each
preset every law flies the same airships in the same wind (seed ``S``, run *i* from the
*i*-th stream). It writes:

* ``runs.csv`` - one row per preset, law and run: status and every metric;
* ``summary.csv`` / ``summary.md`` - per preset and law, computed from ``runs.csv`` alone
  (:func:`summarise`): success, the fractions of time within 1 km and 5 km, the p95 and
  maximum excursion, energy per day, time saturated, peak airspeed and thrust;
* ``excursion_ecdf.png`` (the runs' p95 excursion, per law, one panel per preset),
  ``energy_vs_excursion.png`` (per law and preset: mean energy per day against mean p95
  excursion) and ``track.png`` (run 0's track of the law holding station best in the
  hardest preset, with the watch circles and the wind);
* ``report.md`` - the verdict in words, every number from the summary.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from stratoship.engine import MetricsOnly, Status, Trajectories
from stratoship.engine.config import STATION_RADII
from stratoship.scenario import Scenario, ScenarioError, scenario_preset
from stratoship.simulate import simulate
from stratoship.study.compare import compared_laws, law_label

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "PRESETS",
    "SUMMARY_COLUMNS",
    "check_station_table",
    "run_station_study",
    "summarise",
    "write_station_study",
]

#: The station presets the study flies by default.
PRESETS: Final[tuple[str, ...]] = ("station-calm", "station-windy", "station-ble")

#: The summary's columns after ``preset`` and ``law``: (name, how it is computed, unit).
SUMMARY_COLUMNS: Final[tuple[tuple[str, str, str], ...]] = (
    ("runs", "runs flown", "count"),
    ("success", "fraction of runs that completed the 24 h", ""),
    ("within_1km", "mean over the runs of the fraction of time within 1 km", ""),
    ("within_5km", "mean over the runs of the fraction of time within 5 km", ""),
    ("p95_excursion", "median over the runs of the 95th-percentile excursion", "m"),
    ("max_excursion", "largest excursion of any run", "m"),
    ("energy_per_day_kwh", "mean energy per day", "kWh"),
    ("saturated_fraction", "mean fraction of samples with the allocation saturated", ""),
    ("peak_airspeed", "largest airspeed of any run", "m/s"),
    ("peak_thrust_fraction", "largest delivered thrust over its limit, any run", ""),
)


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    """The study's summary from its per-run table (``runs.csv``), one row per preset and law.

    Statistics over the completed runs, except ``runs`` and ``success`` (every run) and the
    maxima (every run's value while it flew).
    """
    import pandas as pd

    rows = []
    for (preset, law), g in runs.groupby(["preset", "law"], sort=False):
        ok = g[g["status"] == Status.OK.label]
        row: dict[str, Any] = {"preset": preset, "law": law, "runs": len(g),
                               "success": len(ok) / len(g)}  # fmt: skip
        row["within_1km"] = float(ok["within_1km"].mean()) if len(ok) else math.nan
        row["within_5km"] = float(ok["within_5km"].mean()) if len(ok) else math.nan
        row["p95_excursion"] = float(ok["p95_excursion"].median()) if len(ok) else math.nan
        row["max_excursion"] = float(g["max_excursion"].max())
        for name in ("energy_per_day_kwh", "saturated_fraction"):
            row[name] = float(ok[name].mean()) if len(ok) and name in ok else math.nan
        for name in ("peak_airspeed", "peak_thrust_fraction"):
            row[name] = float(g[name].max()) if name in g else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def _scenario(name: str, duration: float | None) -> Scenario:
    sc = scenario_preset(name)
    if duration is not None:
        sc = sc.with_changes(duration=duration)
    if sc.wind.field is not None:
        try:
            sc.wind.field.require()
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    return sc


def run_station_study(
    out: Path,
    *,
    runs: int = 100,
    laws: Sequence[str] | None = None,
    presets: Sequence[str] = PRESETS,
    seed: int = 0,
    duration: float | None = None,
    say: Callable[[str], None] = lambda _: None,
) -> list[Path]:
    """Fly the study and write its files into ``out``; the paths written.

    Parameters
    ----------
    out : pathlib.Path
    runs : int
        Airships per preset (every law flies the same ones).
    laws : sequence of str, optional
        Default every law but ``none``.
    presets : sequence of str
        Scenario presets (default :data:`PRESETS`).
    seed : int
    duration : float, optional
        Shorten every preset's horizon, s (a quick look; the presets fly 24 h).
    say : callable
        Receives one line per campaign flown.

    Returns
    -------
    list of pathlib.Path
    """
    import pandas as pd

    scenarios = {name: _scenario(name, duration) for name in presets}
    names = list(laws) if laws else compared_laws(next(iter(scenarios.values())))
    frames = []
    for preset, sc in scenarios.items():
        for law in names:
            batch = simulate(sc, controller=law, runs=runs, seed=seed, save=MetricsOnly())
            frame = batch.to_dataframe()
            frame.insert(0, "law", law)
            frame.insert(0, "preset", preset)
            frames.append(frame.drop(columns=["controller"]))
            say(f"{preset}: {law} flown ({runs} runs)")
    table = pd.concat(frames, ignore_index=True)
    return write_station_study(out, table, seed=seed, duration=duration)


def check_station_table(table: pd.DataFrame) -> tuple[list[str], int]:
    """The presets of a study's per-run table, in order, and its runs per preset and law.

    Raises
    ------
    ValueError
        A table without the study's columns, with a run in it twice, or with presets and
        laws flown at different run counts.
    """
    missing = [c for c in ("preset", "law", "run", "status") if c not in table.columns]
    if missing:
        raise ValueError(f"the study's table needs the columns {missing}")
    twice = table.duplicated(["preset", "law", "run"])
    if twice.any():
        first = table.loc[twice, ["preset", "law", "run"]].iloc[0].tolist()
        raise ValueError(f"a run is in the table twice (preset, law, run): {first}")
    counts = table.groupby(["preset", "law"], sort=False)["run"].count()
    if counts.empty or counts.nunique() != 1:
        raise ValueError(
            f"every preset and law must have flown the same runs, got {counts.to_dict()}"
        )
    return list(dict.fromkeys(table["preset"])), int(counts.iloc[0])


def write_station_study(
    out: Path, table: pd.DataFrame, *, seed: int = 0, duration: float | None = None
) -> list[Path]:
    """Write a study's files into ``out`` from its per-run table; the paths written.

    :func:`run_station_study`'s second half, on its own so that a study flown in parts
    (presets flown apart, on other machines or at other times, with the same seed and
    run count) is written as one: ``pd.concat`` of their ``runs.csv`` tables
    (``pandas.read_csv``), then this. The figures' track is flown again (run 0 of the best
    law in the last preset of the table).

    Parameters
    ----------
    out : pathlib.Path
    table : pandas.DataFrame
        One row per preset, law and run (a ``runs.csv``): columns ``preset``, ``law``,
        ``run``, ``status`` and the metrics.
    seed : int
        The seed the runs were flown with.
    duration : float, optional
        The shortened horizon they were flown over, s (default: the presets' 24 h).

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    ValueError
        A table without the study's columns, with a run in it twice, or with presets flown
        at different run counts.
    """
    presets, runs = check_station_table(table)
    scenarios = {name: _scenario(name, duration) for name in presets}
    out.mkdir(parents=True, exist_ok=True)
    paths = {"runs.csv": out / "runs.csv", "summary.csv": out / "summary.csv"}
    table.to_csv(paths["runs.csv"], index=False, float_format="%.17g")
    summary = summarise(table)
    summary.to_csv(paths["summary.csv"], index=False, float_format="%.17g")
    paths["summary.md"] = out / "summary.md"
    paths["summary.md"].write_text(_markdown(summary))
    best = _best(summary)
    hardest = presets[-1] if presets else None
    paths.update(_figures(out, table, summary, scenarios, best, hardest, seed))
    paths["report.md"] = out / "report.md"
    paths["report.md"].write_text(_report(summary, table, scenarios, runs, seed, duration,
                                          paths))  # fmt: skip
    return list(paths.values())


def _best(summary: pd.DataFrame) -> dict[str, str]:
    """Per preset, the law holding station best: most time within 1 km, then least energy."""
    out = {}
    for preset, g in summary.groupby("preset", sort=False):
        ranked = g.sort_values(["within_1km", "energy_per_day_kwh"], ascending=[False, True])
        out[str(preset)] = str(ranked.iloc[0]["law"])
    return out


def _fmt(value: float, unit: str) -> str:
    if not math.isfinite(value):
        return "n/a"
    if unit == "count":
        return f"{value:.0f}"
    if unit == "":
        return f"{value:.3f}"
    return f"{value:.4g}"


def _pct(value: float) -> str:
    return f"{value:.1%}" if math.isfinite(value) else "n/a"


def _markdown(summary: pd.DataFrame) -> str:
    plain = ("", "count")
    head = ["preset", "law", *(n if u in plain else f"{n} ({u})" for n, _, u in SUMMARY_COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in summary.iterrows():
        cells = [str(r["preset"]), law_label(str(r["law"]))]
        cells += [_fmt(float(r[n]), u) for n, _, u in SUMMARY_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    notes = [f"- `{n}`: {how}" + (f", {u}" if u not in ("", "count") else "")
             for n, how, u in SUMMARY_COLUMNS]  # fmt: skip
    return "\n".join([*lines, "", *notes, ""])


def _figures(
    out: Path, table: pd.DataFrame, summary: pd.DataFrame, scenarios: dict[str, Scenario],
    best: dict[str, str], hardest: str | None, seed: int,
) -> dict[str, Path]:  # fmt: skip
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    paths: dict[str, Path] = {}
    presets = list(scenarios)
    fig, axes = plt.subplots(1, len(presets), figsize=(4.5 * len(presets), 4), squeeze=False)
    for ax, preset in zip(axes[0], presets, strict=True):
        g = table[table["preset"] == preset]
        for law, h in g.groupby("law", sort=False):
            x = np.sort(h["p95_excursion"].to_numpy(dtype=float))
            x = x[np.isfinite(x)]
            if x.size:
                ax.step(
                    x, np.arange(1, x.size + 1) / x.size, where="post", label=law_label(str(law))
                )
        for radius in STATION_RADII:
            ax.axvline(radius, color="0.5", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("p95 excursion of a run (m)")
        ax.set_title(preset)
    axes[0, 0].set_ylabel("fraction of runs")
    axes[0, -1].legend(fontsize=7)
    fig.tight_layout()
    paths["excursion_ecdf.png"] = out / "excursion_ecdf.png"
    fig.savefig(paths["excursion_ecdf.png"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for i, preset in enumerate(presets):
        g = summary[summary["preset"] == preset]
        ax.scatter(g["p95_excursion"], g["energy_per_day_kwh"], marker="osD^v"[i % 5],
                   label=preset)  # fmt: skip
        for _, r in g.iterrows():
            ax.annotate(law_label(str(r["law"])), (r["p95_excursion"], r["energy_per_day_kwh"]),
                        fontsize=6, xytext=(2, 2), textcoords="offset points")  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("median p95 excursion (m)")
    ax.set_ylabel("mean energy per day (kWh)")
    ax.set_title("Energy against excursion, per law")
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths["energy_vs_excursion.png"] = out / "energy_vs_excursion.png"
    fig.savefig(paths["energy_vs_excursion.png"], dpi=110)
    plt.close(fig)

    if hardest is not None:
        sc, law = scenarios[hardest], best[hardest]
        run = simulate(sc, controller=law, runs=1, seed=seed,
                       save=Trajectories(every=sc.keep_every))[0]  # fmt: skip
        fig, ax = plt.subplots(figsize=(6, 6))
        x0, y0 = sc.eta_d[0], sc.eta_d[1]
        far = float(np.nanmax(np.hypot(run["x"] - x0, run["y"] - y0)))
        span = max(1.2 * STATION_RADII[0], 1.1 * far)
        ax.plot(run["x"], run["y"], lw=1.0, color="C0", label=f"{law_label(law)}, run 0")
        shown = [r for r in STATION_RADII if r <= span]
        for radius in shown:
            ax.add_patch(matplotlib.patches.Circle((x0, y0), radius, fill=False, ls=":",
                                                   color="C3"))  # fmt: skip
        step = max(1, len(run.t) // 24)
        speed = float(np.nanmax(np.hypot(run["wind_x"], run["wind_y"]))) or 1.0
        ax.quiver(run["x"][::step], run["y"][::step], run["wind_x"][::step],
                  run["wind_y"][::step], color="C2", alpha=0.5, width=0.004, angles="xy",
                  scale_units="xy", scale=speed / (0.15 * span),
                  label=f"wind at the airship (longest {speed:.3g} m/s)")  # fmt: skip
        ax.set_xlim(x0 - span, x0 + span)
        ax.set_ylim(y0 - span, y0 + span)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        circles = " and ".join(f"{r / 1000:g}" for r in shown)
        ax.set_title(f"{hardest}: {sc.duration / 3600:g} h, watch circle{'s' * (len(shown) > 1)}"
                     f" {circles} km")  # fmt: skip
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        paths["track.png"] = out / "track.png"
        fig.savefig(paths["track.png"], dpi=110)
        plt.close(fig)
    return paths


def _report(
    summary: pd.DataFrame, table: pd.DataFrame, scenarios: dict[str, Scenario], runs: int,
    seed: int, duration: float | None, paths: dict[str, Path],
) -> str:  # fmt: skip
    from stratoship.actuators.haps20 import V_TOP

    lines = [
        "# Station keeping: which law keeps haps20 on station, at what energy",
        "",
        f"{runs} paired airships per preset (seed {seed}; every law flies the same airships "
        "in the same wind), the physical `haps20` airship with its three 1 kN propellers. "
        + (f"Horizon shortened to {duration:g} s (a quick look, not the study's 24 h). "
           if duration is not None else "")
        + "Every number below is in summary.csv, computed from runs.csv.",
        "",
    ]  # fmt: skip
    for preset, sc in scenarios.items():
        g = summary[summary["preset"] == preset].sort_values(
            ["within_1km", "energy_per_day_kwh"], ascending=[False, True]
        )
        top = g.iloc[0]
        held = float(top["within_1km"]) >= 0.5
        lines += [f"## {preset}", "", sc.description, ""]
        flown = table[table["preset"] == preset]
        mean_wind, gusts = float(flown["wind_mean"].mean()), float(flown["wind_max"].max())
        verdict = (
            "below the airship's top airspeed: holdable in principle"
            if mean_wind < V_TOP
            else "at or above the airship's top airspeed: no law can hold station"
        )
        lines.append(f"- The wind met: mean {mean_wind:.3g} m/s over the runs, up to "
                     f"{gusts:.3g} m/s, against haps20's top airspeed of {V_TOP:g} m/s: "
                     f"{verdict}.")  # fmt: skip
        lead = "Best" if held else "No law holds station here; the best"
        lines.append(
            f"- {lead}: **{law_label(str(top['law']))}**, within 1 km "
            f"{_pct(top['within_1km'])} of the time (within 5 km {_pct(top['within_5km'])}), "
            f"median p95 excursion {_fmt(float(top['p95_excursion']), 'm')} m, "
            f"{_fmt(float(top['energy_per_day_kwh']), 'kWh')} kWh per day."
        )
        for _, r in g.iloc[1:].iterrows():
            fails = []
            if r["success"] == 0.0:
                fails.append("every run failed")
            elif r["success"] < 1.0:
                fails.append(f"{1.0 - r['success']:.0%} of its runs failed")
            if r["within_1km"] < 0.5:
                fails.append(f"within 1 km only {_pct(r['within_1km'])} of the time")
            if r["saturated_fraction"] > 0.5:
                fails.append(f"saturated {_pct(r['saturated_fraction'])} of the time")
            tail = "; ".join(fails) if fails else "holds station"
            lines.append(
                f"- {law_label(str(r['law']))}: within 1 km {_pct(r['within_1km'])}, "
                f"{_fmt(float(r['energy_per_day_kwh']), 'kWh')} kWh/day ({tail})."
            )
        lines.append("")
    lines += ["## The table", "", _markdown(summary), "## Figures", ""]
    for name, caption in (("excursion_ecdf.png", "ECDF of the runs' p95 excursion."),
                          ("energy_vs_excursion.png", "Energy per day against excursion."),
                          ("track.png", "Run 0's track, watch circles and wind.")):  # fmt: skip
        if name in paths:
            lines += [f"![{caption}]({name})", "", caption, ""]
    return "\n".join(lines)
