"""The ``stratoship`` command line.

Every bad input (an unknown key, a wrong type, a bad value, a missing file, ...) exits with
status 2 and one line on stderr naming the field and the value; no traceback.
"""

from __future__ import annotations

import gc
import json
import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from typer._click import exceptions as click_exc  # typer >= 0.29 vendors click

from stratoship.bounds import SizeError
from stratoship.control.registry import PluginError, law_names, load_plugin
from stratoship.engine.codegen import KernelError
from stratoship.scenario import PRESET_NAMES, Scenario, ScenarioError, scenario_preset

__all__ = ["app", "main"]

app = typer.Typer(
    name="stratoship",
    help="Positioning control of stratospheric airships (Yang 2019 and beyond).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
scenario_app = typer.Typer(help="Scenario presets and files.", no_args_is_help=True)
app.add_typer(scenario_app, name="scenario")
controllers_app = typer.Typer(help="The control laws.", no_args_is_help=True)
app.add_typer(controllers_app, name="controllers")
study_app = typer.Typer(help="Studies over the laws and presets.", no_args_is_help=True)
app.add_typer(study_app, name="study")


class InputError(Exception):
    """Bad user input: reported as one line, exit status 2."""


def load_scenario(name_or_path: str, plugins: list[Path] | None = None) -> Scenario:
    """A preset name or a path to a ``.toml`` scenario file, with the ``--plugin`` files.

    The plugin files are loaded first (their laws may be named in the file) and recorded
    in the scenario (absolute paths), so that a campaign's workers load them too.
    """
    paths = load_plugins(plugins)
    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        sc = Scenario.from_file(name_or_path)
    else:
        sc = scenario_preset(name_or_path)
    if sc.wind.field is not None:  # an optional extra: refuse now, not part-way
        try:
            sc.wind.field.require()
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    if paths:
        sc = sc.with_changes(plugins=tuple(dict.fromkeys((*sc.plugins, *paths))))
    return sc


def load_plugins(plugins: list[Path] | None) -> tuple[str, ...]:
    """Load ``--plugin`` files; their absolute paths."""
    paths = []
    for plugin in plugins or []:
        load_plugin(plugin)  # PluginError names the file and the problem
        paths.append(str(Path(plugin).expanduser().resolve()))
    return tuple(paths)


def _check_controller(name: str | None) -> str | None:
    if name is not None and name not in law_names():
        raise InputError(f"--controller must be one of {law_names()}, got {name!r}")
    return name


ScenarioOpt = Annotated[
    str,
    typer.Option("--scenario", help=f"Preset ({', '.join(PRESET_NAMES)}) or a .toml file."),
]
OutOpt = Annotated[Path, typer.Option("--out", help="Output directory.")]
PluginOpt = Annotated[
    list[Path] | None,
    typer.Option("--plugin", help="A .py file defining your own law (repeatable)."),
]
FormatOpt = Annotated[
    str,
    typer.Option("--format", help="File format of the trajectory and runs tables: csv, "
                 "parquet, netcdf or mat (metrics.json stays JSON).", metavar="FORMAT"),
]  # fmt: skip
HtmlOpt = Annotated[
    bool, typer.Option("--html", help="Also write OUT/report.html (see `stratoship report`).")
]


@app.command()
def simulate(
    scenario: ScenarioOpt = "yang2019",
    controller: Annotated[
        str | None,
        typer.Option(
            "--controller", help="A law (`stratoship controllers list`; default: scenario's)."
        ),
    ] = None,
    runs: Annotated[int, typer.Option("--runs", help="Number of runs (>= 1).")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Root seed of the draws (>= 0).")] = 0,
    nominal: Annotated[
        bool, typer.Option("--nominal", help="Turn the parameter uncertainty off.")
    ] = False,
    out: OutOpt = Path("out"),
    plugin: PluginOpt = None,
    every: Annotated[
        float | None,
        typer.Option(
            "--every",
            help="Keep one row of trajectory.csv per SECONDS (a whole number of dt; default "
            "the scenario's [output] every, else every sample). Metrics see every step.",
            metavar="SECONDS",
        ),
    ] = None,
    fmt: FormatOpt = "csv",
) -> None:
    """Simulate a scenario; write trajectory.EXT and metrics.json (run 0), runs.EXT (N > 1)."""
    if runs < 1:
        raise InputError(f"--runs must be >= 1, got {runs}")
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    _check_format(fmt)
    sc = load_scenario(scenario, plugin)
    _check_controller(controller)
    if every is not None:
        from stratoship.scenario import keep_every

        try:
            keep_every(every, sc.dt, where="--every")
        except ValueError as exc:
            raise InputError(str(exc)) from None
        sc = sc.with_changes(output_every=every)
    _preflight_simulate(sc, runs=runs, seed=seed, nominal=nominal)
    _prepare_out(out)

    from stratoship.engine import Trajectories
    from stratoship.export import EXTENSIONS, write_table, write_trajectory
    from stratoship.simulate import simulate as run

    # one batch: every run's metrics, run 0's trajectory
    batch = run(sc, controller=controller, runs=runs, seed=seed, nominal=nominal,
                save=Trajectories(every=sc.keep_every, runs=(0,)))  # fmt: skip
    result = batch[0]
    write_trajectory(result, out, fmt)  # csv: the bytes of write_csv, as always
    record = result.metrics_record()
    (out / "metrics.json").write_text(
        json.dumps({k: _finite_or_none(v) for k, v in record.items()}, indent=2) + "\n"
    )
    if runs > 1:
        write_table(batch.columns(), out / f"runs{EXTENSIONS[fmt]}", fmt)
    status = result.status.label
    typer.echo(
        f"{result.controller} on {sc.name}: run 0 {status}, settling time "
        f"{result.metrics['settling_time']:.2f} s, final position error "
        f"{result.metrics['final_position_error']:.3g} m -> {out}"
    )


@scenario_app.command("show")
def scenario_show(name: Annotated[str, typer.Argument(help="Preset name or .toml file.")]) -> None:
    """Print a scenario as TOML (``--scenario FILE.toml`` takes it back unchanged)."""
    typer.echo(load_scenario(name).to_toml(), nl=False)


@scenario_app.command("list")
def scenario_list() -> None:
    """List the scenario presets."""
    for name in PRESET_NAMES:
        typer.echo(f"{name}: {scenario_preset(name).description}")


@controllers_app.command("list")
def controllers_list(plugin: PluginOpt = None) -> None:
    """Print the name of every law, one per line (the built-in ones, then the plugins')."""
    load_plugins(plugin)
    for name in law_names():
        typer.echo(name)


@app.command()
def reproduce(
    out: OutOpt = Path("results/yang2019"),
    scenario: ScenarioOpt = "yang2019",
    seed: Annotated[int, typer.Option("--seed", help="Root seed of the draws (>= 0).")] = 0,
    runs: Annotated[
        int, typer.Option("--runs", help="Monte Carlo runs per law for the robustness table.")
    ] = 200,
    html: HtmlOpt = False,
) -> None:
    """Reproduce the paper's Section 4: figures, comparison table and report in OUT."""
    if runs < 1:
        raise InputError(f"--runs must be >= 1, got {runs}")
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    sc = load_scenario(scenario)
    _prepare_out(out)
    from stratoship.study.yang2019 import reproduce as run_study

    written = run_study(sc, out=out, seed=seed, runs=runs)
    for path in written:
        typer.echo(str(path))
    if html:
        typer.echo(str(_write_html(out)))


@app.command()
def campaign(
    scenario: ScenarioOpt = "yang2019",
    controllers: Annotated[
        str,
        typer.Option("--controllers", help="Comma-separated laws, each flies every airship."),
    ] = "smc,ntsmc,fls-ftsmc",
    runs: Annotated[int, typer.Option("--runs", help="Perturbed airships (>= 1).")] = 1000,
    seed: Annotated[int, typer.Option("--seed", help="Root seed of the draws (>= 0).")] = 0,
    out: OutOpt = Path("campaign"),
    plugin: PluginOpt = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Start a local Dask cluster of K worker processes."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Use the Dask cluster at ADDRESS (tcp://host:8786)."),
    ] = None,
    chunk_size: Annotated[
        int | None,
        typer.Option(
            "--chunk-size", help="Runs per task (default: about 8 chunks of 100-1000 runs)."
        ),
    ] = None,
    save_trajectories: Annotated[
        bool,
        typer.Option("--save-trajectories", help="Keep decimated trajectories (NetCDF)."),
    ] = False,
    trajectory_every: Annotated[
        float | None,
        typer.Option("--trajectory-every", help="Trajectory decimation interval, s (default 1 s)."),
    ] = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", help="No progress bar, no summary line.")
    ] = False,
    html: HtmlOpt = False,
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="parquet: the tables as today; mat: also runs.mat and "
            "summary.mat (MATLAB) beside them.",
            metavar="FORMAT",
        ),
    ] = "parquet",
) -> None:
    """Monte Carlo campaign: every controller flies the same N perturbed airships.

    Writes OUT/runs/ (Parquet dataset), summary.csv, summary.md and plots/; resumes an
    interrupted campaign and does nothing for a finished one.
    `stratoship campaign verify DIR` checks a finished campaign.
    """
    from stratoship.campaign import (
        CampaignError,
        CampaignSpec,
        DaskLocal,
        DaskScheduler,
        Executor,
        InProcess,
        run_campaign,
    )

    if workers is not None and scheduler is not None:
        raise InputError(
            f"--workers and --scheduler exclude each other, got {workers!r} and {scheduler!r}"
        )
    if trajectory_every is not None and not save_trajectories:
        raise InputError(
            f"--trajectory-every needs --save-trajectories, got {trajectory_every!r} without it"
        )
    from stratoship.export import CAMPAIGN_FORMATS, export_campaign

    _check_format(fmt, CAMPAIGN_FORMATS)
    names = tuple(name.strip() for name in controllers.split(",") if name.strip())
    sc = load_scenario(scenario, plugin)
    try:
        spec = CampaignSpec(
            sc, names, runs=runs, seed=seed,
            trajectory_every=(1.0 if trajectory_every is None else trajectory_every)
            if save_trajectories
            else None,
        )  # fmt: skip
        executor: Executor = (
            DaskLocal(workers) if workers is not None
            else DaskScheduler(scheduler) if scheduler is not None
            else InProcess()
        )  # fmt: skip
        show = not quiet and sys.stdout.isatty()
        outcome = run_campaign(spec, out, executor=executor, chunk_size=chunk_size, progress=show,
                               notify=_warn)  # fmt: skip
        exported = export_campaign(out, fmt)
    except CampaignError as exc:
        raise InputError(str(exc)) from None
    page = _write_html(out) if html else None
    if quiet:
        return
    if page is not None:
        typer.echo(f"report: {page}")
    if exported:
        typer.echo(f"exported: {', '.join(map(str, exported))}")
    if outcome.simulated_runs == 0 and not outcome.written:
        typer.echo(f"campaign in {out} is complete: nothing to do")
        return
    resumed = f"resumed ({outcome.resumed_runs} runs were done); " if outcome.resumed_runs else ""
    rate = outcome.run_steps / outcome.simulation_seconds if outcome.simulation_seconds else 0.0
    typer.echo(
        f"{resumed}{outcome.simulated_runs} runs in {outcome.simulation_seconds:.1f} s "
        f"({rate:.3g} run-steps/s) -> {out}/runs, {out}/summary.md, {out}/plots"
    )


@app.command()
def report(
    directory: Annotated[
        Path, typer.Argument(help="An output directory of stratoship.", metavar="DIR")
    ],
    title: Annotated[
        str | None,
        typer.Option("--title", help="Page title (default: report.md's first heading)."),
    ] = None,
    max_rows: Annotated[
        int | None,
        typer.Option("--max-rows", help="Rows shown of each table (default 200).", metavar="N"),
    ] = None,
) -> None:
    """Write DIR/report.html: one self-contained page of DIR's report, figures and tables."""
    if max_rows is not None and max_rows < 1:
        raise InputError(f"--max-rows must be >= 1, got {max_rows}")
    typer.echo(str(_write_html(directory, title=title, max_rows=max_rows)))


def _write_html(directory: Path, *, title: str | None = None, max_rows: int | None = None) -> Path:
    """``stratoship.report.write_html``; its ReportError as bad input (exit status 2)."""
    from stratoship.report import DEFAULT_MAX_ROWS, ReportError, write_html

    try:
        return write_html(directory, title=title, max_rows=max_rows or DEFAULT_MAX_ROWS)
    except ReportError as exc:
        raise InputError(str(exc)) from None
    except OSError as exc:
        page = str(Path(directory) / "report.html")
        raise InputError(f"DIR: cannot write {page!r}: {exc.strerror or exc}") from None


@app.command()
def tune(
    out: OutOpt = Path("tune"),
    scenario: ScenarioOpt = "yang2019",
    controller: Annotated[str, typer.Option("--controller", help="The law to tune.")] = "smc",
    trials: Annotated[int, typer.Option("--trials", help="Completed trials wanted (>= 1).")] = 50,
    runs: Annotated[int, typer.Option("--runs", help="Paired airships per trial (>= 1).")] = 20,
    objective: Annotated[
        list[str] | None,
        typer.Option(
            "--objective",
            help="Minimised; repeat for a Pareto front "
            "(settling-mean, settling-p95, itae, iae, effort, final-error).",
        ),
    ] = None,
    gains: Annotated[
        str | None,
        typer.Option(
            "--gains", help="Comma-separated gains to search (default: the law's tunable ones)."
        ),
    ] = None,
    ranges: Annotated[
        list[str] | None,
        typer.Option(
            "--range", help="NAME=LOW:HIGH replacing a declared range (alpha, alpha.psi)."
        ),
    ] = None,
    shared: Annotated[
        bool, typer.Option("--shared", help="One value for the three axes of each gain.")
    ] = False,
    sampler: Annotated[str, typer.Option("--sampler", help="tpe, cmaes, random or nsga2.")] = "tpe",
    storage: Annotated[
        str | None,
        typer.Option("--storage", help="Optuna RDB URL (default sqlite:///OUT/study.db)."),
    ] = None,
    study: Annotated[str, typer.Option("--study", help="Study name in the storage.")] = "tune",
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Run trials on a local Dask cluster of K workers."),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Run trials on the Dask cluster at ADDRESS.")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Root seed: draws and sampler (>= 0).")] = 0,
    batch: Annotated[
        int,
        typer.Option(
            "--batch", help="Trials asked per generation (sets the trials, not the workers)."
        ),
    ] = 4,
    max_airspeed: Annotated[
        float | None, typer.Option("--max-airspeed", help="Penalise peak airspeed above, m/s.")
    ] = None,
    max_force: Annotated[
        float | None, typer.Option("--max-force", help="Penalise peak |X| or |Y| above, N.")
    ] = None,
    max_chatter: Annotated[
        float | None, typer.Option("--max-chatter", help="Penalise force chattering above, N/s.")
    ] = None,
    max_final_error: Annotated[
        float | None,
        typer.Option("--max-final-error", help="Penalise a final position error above, m."),
    ] = None,
    max_final_yaw: Annotated[
        float | None,
        typer.Option("--max-final-yaw", help="Penalise a final yaw error above, rad."),
    ] = None,
    penalty: Annotated[float, typer.Option("--penalty", help="Penalty weight P (>= 0).")] = 10.0,
    validate_runs: Annotated[
        int | None,
        typer.Option(
            "--validate-runs", help="Fresh airships validating the best gains (default --runs)."
        ),
    ] = None,
    nominal: Annotated[bool, typer.Option("--nominal", help="No parameter uncertainty.")] = False,
    plugin: PluginOpt = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar, no summary.")] = False,
    html: HtmlOpt = False,
) -> None:
    """Tune a law's gains over paired Monte Carlo campaigns (Optuna; docs/tuning.md).

    Writes OUT/best.toml, trials.csv, trials.parquet, summary.json, figures and report.md;
    the study lives in OUT/study.db (or --storage): run the command again to resume it.
    """  # fmt: skip
    from stratoship.campaign import CampaignError, DaskLocal, DaskScheduler, Executor, InProcess
    from stratoship.tuning import SearchSpace, TuneError, TuneSpec, parse_range, run_tuning

    if workers is not None and scheduler is not None:
        raise InputError(
            f"--workers and --scheduler exclude each other, got {workers!r} and {scheduler!r}"
        )
    sc = load_scenario(scenario, plugin)
    _check_controller(controller)
    try:
        law = sc.law(controller)
        space = SearchSpace.build(
            law, gains=[g.strip() for g in gains.split(",") if g.strip()] if gains else None,
            ranges=[parse_range(r) for r in ranges or []], shared=shared,
        )  # fmt: skip
        asked = {"peak_airspeed": max_airspeed, "peak_force": max_force,
                 "chatter_force": max_chatter, "final_position_error": max_final_error,
                 "final_yaw_error": max_final_yaw}  # fmt: skip
        limits = {name: value for name, value in asked.items() if value is not None}
        spec = TuneSpec(
            scenario=sc, space=space, trials=trials, runs=runs,
            objectives=tuple(objective or ("settling-mean",)), limits=limits, penalty=penalty,
            sampler=sampler, seed=seed, batch=batch,
            validate_runs=runs if validate_runs is None else validate_runs, nominal=nominal,
        )  # fmt: skip
        executor: Executor = (
            DaskLocal(workers) if workers is not None
            else DaskScheduler(scheduler) if scheduler is not None
            else InProcess()
        )  # fmt: skip
        show = not quiet and sys.stdout.isatty()
        run_tuning(spec, out, storage=storage, study_name=study, executor=executor,
                   progress=show, say=_warn)  # fmt: skip
    except (TuneError, CampaignError, ValueError) as exc:
        raise InputError(str(exc)) from None
    page = _write_html(out, title=f"Tuning {controller}") if html else None
    if quiet:
        return
    summary = json.loads((out / "summary.json").read_text())

    def values(draws: str, who: str) -> str:
        return ", ".join(f"{v:.6g}" for v in summary[draws][who]["values"])

    typer.echo(
        f"{controller}: best {values('tuning', 'best')} (scenario's gains "
        f"{values('tuning', 'defaults')}; on fresh draws {values('validation', 'best')}) "
        f"after {summary['trials']} trials -> {out}/best.toml, {out}/report.md"
        + (f", {page}" if page is not None else "")
    )


@app.command()
def animate(
    run_dir: Annotated[
        Path, typer.Argument(help="A `stratoship simulate --out` directory.", metavar="RUN_DIR")
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="FILE.gif (Pillow) or FILE.mp4 (ffmpeg); default RUN_DIR/track.gif."
        ),
    ] = None,
    fps: Annotated[int, typer.Option("--fps", help="Frames per second (> 0).")] = 10,
    every: Annotated[
        int | None,
        typer.Option(
            "--every",
            help="One frame per K rows of the trajectory (>= 1; default about 200 frames).",
            metavar="K",
        ),
    ] = None,
    scenario: Annotated[
        str | None,
        typer.Option(
            "--scenario",
            help="The run's scenario (its watch circle); default RUN_DIR/scenario.toml if there.",
        ),
    ] = None,
) -> None:
    """Animate a run: the hull to scale, its trail, the target, thrust and wind arrows."""
    from stratoship.animate import AnimateError, check_request
    from stratoship.animate import animate as write_animation

    path = run_dir / "track.gif" if out is None else out
    try:
        check_request(path, fps=fps, every=every)
        sc = load_scenario(scenario) if scenario is not None else None
        made = write_animation(run_dir, path, fps=fps, every=every, scenario=sc)
    except AnimateError as exc:
        raise InputError(str(exc)) from None
    typer.echo(f"{made.path}: {made.frames} frames (one per {made.every} rows) at {made.fps} fps")


@study_app.command("station-keeping")
def study_station_keeping(
    out: OutOpt = Path("results/station-keeping"),
    runs: Annotated[int, typer.Option("--runs", help="Paired airships per preset (>= 1).")] = 100,
    laws: Annotated[
        str | None, typer.Option("--laws", help="Comma-separated laws (default: every law).")
    ] = None,
    presets: Annotated[
        str, typer.Option("--presets", help="Comma-separated station presets.")
    ] = "station-calm,station-windy,station-ble",
    seed: Annotated[int, typer.Option("--seed", help="Root seed of the draws (>= 0).")] = 0,
    duration: Annotated[
        float | None,
        typer.Option("--duration", help="Shorten each preset's 24 h, s (a quick look)."),
    ] = None,
    html: HtmlOpt = False,
    merge: Annotated[
        str | None,
        typer.Option(
            "--merge",
            help="Comma-separated study folders flown in parts (the same --seed and run "
            "count): write them as one study into --out, flying nothing.",
        ),
    ] = None,
) -> None:
    """Does each law keep haps20 on station, at what energy per day (docs/station-keeping.md)."""
    from stratoship.study.station import run_station_study

    if merge is not None:
        _merge_station_studies(merge, out, seed=seed, duration=duration, html=html)
        return
    if runs < 1:
        raise InputError(f"--runs must be >= 1, got {runs}")
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    if duration is not None and not duration > 0.0:
        raise InputError(f"--duration must be > 0, got {duration}")
    names = [n.strip() for n in laws.split(",") if n.strip()] if laws else None
    for name in names or []:
        _check_controller(name)
    chosen = [p.strip() for p in presets.split(",") if p.strip()]
    for name in chosen:
        if name not in PRESET_NAMES:
            raise InputError(f"--presets: {name!r} is not a preset; presets: {list(PRESET_NAMES)}")
    if not chosen:
        raise InputError("--presets: give at least one preset")
    _prepare_out(out)

    def say(message: str) -> None:
        typer.echo(message, err=True)

    written = run_station_study(out, runs=runs, laws=names, presets=chosen, seed=seed,
                                duration=duration, say=say)  # fmt: skip
    for path in written:
        typer.echo(str(path))
    if html:
        typer.echo(str(_write_html(out, title="Station keeping")))


def _merge_station_studies(
    merge: str, out: Path, *, seed: int, duration: float | None, html: bool
) -> None:
    """``study station-keeping --merge A,B``: the parts' ``runs.csv`` written as one study."""
    import pandas as pd

    from stratoship.study.station import check_station_table, write_station_study

    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    if duration is not None and not duration > 0.0:
        raise InputError(f"--duration must be > 0, got {duration}")
    folders = [Path(p.strip()) for p in merge.split(",") if p.strip()]
    if not folders:
        raise InputError("--merge: give at least one study folder")
    tables = []
    for folder in folders:
        path = folder / "runs.csv"
        if not path.is_file():
            raise InputError(f"--merge: {str(folder)!r} has no runs.csv (not a study folder)")
        try:
            tables.append(pd.read_csv(path))
        except (ValueError, OSError) as exc:
            raise InputError(f"--merge: cannot read {str(path)!r}: {exc}") from None
    table = pd.concat(tables, ignore_index=True)
    try:
        presets, _ = check_station_table(table)
    except ValueError as exc:
        raise InputError(f"--merge: {exc}") from None
    for name in presets:
        if name not in PRESET_NAMES:
            raise InputError(f"--merge: {name!r} in runs.csv is not a preset")
    _prepare_out(out)
    written = write_station_study(out, table, seed=seed, duration=duration)
    for path in written:
        typer.echo(str(path))
    if html:
        typer.echo(str(_write_html(out, title="Station keeping")))


verify_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False,
                         rich_markup_mode=None)  # fmt: skip


@verify_app.command()
def campaign_verify(
    directory: Annotated[Path, typer.Argument(help="The campaign directory DIR.")],
) -> None:
    """Verify a finished campaign in DIR: manifest, parts, checksums, runs and summary.

    Writes nothing. Exit status 0 if all match; 2 if anything is wrong, each problem on
    stdout and a one-line summary on stderr.
    """
    from stratoship.campaign import CampaignError
    from stratoship.campaign.verify import verify_campaign

    try:
        report = verify_campaign(directory)
    except CampaignError as exc:
        raise InputError(str(exc)) from None
    if not report.ok:
        for problem in report.problems:
            typer.echo(problem)
        raise InputError(report.summary)
    typer.echo(report.summary)


def _route(args: list[str]) -> tuple[typer.Typer, str, list[str]]:
    """``campaign verify ...`` goes to its own command; everything else to ``app``."""
    if args[:2] == ["campaign", "verify"]:
        return verify_app, "stratoship campaign verify", args[2:]
    return app, "stratoship", args


def _check_format(fmt: str, allowed: tuple[str, ...] | None = None) -> None:
    from stratoship.export import FORMATS, ExportError, check_format

    try:
        check_format(fmt, allowed=FORMATS if allowed is None else allowed)
    except ExportError as exc:
        raise InputError(str(exc)) from None


def _warn(message: str) -> None:
    typer.echo(f"stratoship: warning: {message}".replace("\n", " "), err=True)


def _preflight_simulate(sc: Scenario, *, runs: int, seed: int, nominal: bool) -> None:
    """Refuse before anything is written what would fail part-way: memory, invalid draws."""
    from stratoship.bounds import require_simulate_memory
    from stratoship.simulate import draw

    require_simulate_memory(runs=runs, n_steps=sc.n_steps, substeps=sc.substeps,
                            every=sc.keep_every)  # fmt: skip
    try:
        draw(sc, seed=seed, stop=runs, nominal=nominal)  # the draws campaign validates too
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _prepare_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create directory {str(out)!r}: {exc.strerror}") from None
    probe = out / ".stratoship-write-test"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"--out: directory {str(out)!r} is not writable: {exc.strerror}") from None


def _finite_or_none(value: object) -> object:
    if (isinstance(value, float) and value != value) or value in (float("inf"), float("-inf")):
        return None
    return value


def _offending_value(exc: click_exc.BadParameter, args: list[str]) -> str:
    """ ", got 'VALUE'" for the command-line value a bad parameter came from, if found."""
    opts = getattr(exc.param, "opts", None) or []
    for i, token in enumerate(args):
        for opt in opts:
            if token == opt and i + 1 < len(args):
                return f", got {args[i + 1]!r}"
            if token.startswith(opt + "="):
                return f", got {token.split('=', 1)[1]!r}"
    return ""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = sys.argv[1:] if argv is None else list(argv)
    target, prog, rest = _route(args)
    try:
        target(args=rest, standalone_mode=False, prog_name=prog)
    except click_exc.NoArgsIsHelpError as exc:
        if exc.ctx is not None:
            typer.echo(exc.ctx.get_help())
        return 0
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.Abort:
        typer.echo("stratoship: aborted", err=True)
        return 1
    except click_exc.UsageError as exc:
        message = exc.format_message()
        if isinstance(exc, click_exc.BadParameter):
            message += _offending_value(exc, args)
        typer.echo(f"stratoship: error: {message}".replace("\n", " "), err=True)
        return 2
    except (InputError, ScenarioError, SizeError, PluginError, KernelError) as exc:
        typer.echo(f"stratoship: error: {exc}".replace("\n", " "), err=True)
        return 2
    except MemoryError:
        typer.echo(
            "stratoship: error: out of memory: the request needs more memory than this "
            "process may use; ask for fewer runs or samples, or set STRATOSHIP_MEMORY_LIMIT "
            "to what the machine has, so that such requests are refused before they start",
            err=True,
        )
        return 2
    return 0


def console() -> NoReturn:
    """The ``stratoship`` console script and ``python -m stratoship``: :func:`main`, then exit
    with its status.

    Before the interpreter's teardown the heap is frozen (:func:`gc.freeze`): the teardown's
    garbage collections would otherwise walk every object numba's compiler left (some 0.2-0.5
    s of a warm ``stratoship simulate --runs 100`` on 2 cores, measured) to free memory the
    process is handing back anyway. Everything else of the teardown (exit handlers, flushing)
    runs as usual. :func:`main` itself leaves the collector alone, for callers in a process
    of their own.
    """
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    console()
