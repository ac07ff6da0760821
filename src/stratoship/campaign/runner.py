"""Running a campaign: chunks of runs as tasks, in-process or on a Dask cluster.

A campaign is ``runs`` perturbed airships (drawn once, :mod:`stratoship.uncertainty`) flown
by each of its controllers: a paired comparison. The work is cut into chunks of
``chunk_size`` consecutive runs; one task is one chunk of one controller, simulated by the
engine's batch kernel (:func:`stratoship.engine.run_batch`, the same code as
``stratoship simulate``) and written as one part of the results store. A run's result
depends only on its own draws, so the table is the same bit for bit whatever the chunk
size, the number of workers or the order in which the tasks finish.

Executors, chosen by passing a small object:

* :class:`InProcess` (default): the tasks one after another, each spread over all cores
  by the compiled batch kernel;
* :class:`DaskLocal`: a ``dask.distributed.LocalCluster`` of ``workers`` single-threaded
  processes started for the campaign;
* :class:`DaskScheduler`: an existing cluster at ``address``.

On Dask the workers simulate and send the tables back; this process writes the parts, so
workers need no shared file system, and a chunk whose worker is lost is recomputed by Dask
on another one.
"""

from __future__ import annotations

import functools
import math
import sys
import time
import uuid
from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import pandas as pd

from stratoship.campaign.store import FORMAT, CampaignError, CampaignStore, scenario_digest
from stratoship.control import CONTROLLERS
from stratoship.engine import CHANNELS, LANES, MetricsOnly, Status, Trajectories
from stratoship.scenario import Scenario
from stratoship.simulate import draw, simulate_draws
from stratoship.uncertainty import Draws

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "TRAJECTORY_CHANNELS",
    "CampaignOutcome",
    "CampaignSpec",
    "DaskLocal",
    "DaskScheduler",
    "Executor",
    "InProcess",
    "default_chunk_size",
    "run_campaign",
    "simulate_chunk",
]

#: Signals kept by ``--save-trajectories`` (float32, decimated).
TRAJECTORY_CHANNELS: Final[tuple[str, ...]] = (
    "x", "y", "psi", "u", "v", "r", "tau_u", "tau_v", "tau_r", "e_x", "e_y", "e_psi",
)  # fmt: skip
_STATUS_NAMES: Final = {int(s): s.label for s in Status}


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign is: the identity recorded in (and checked against) its manifest.

    Parameters
    ----------
    scenario : Scenario
        The study; its ``[uncertainty]`` section describes the draws.
    controllers : tuple of str
        Laws to compare (keys of :data:`stratoship.control.CONTROLLERS`), in table order.
    runs : int
        Number of perturbed airships (>= 1); every controller flies all of them.
    seed : int
        Root seed of the draws (>= 0).
    trajectory_every : float or None
        Keep trajectories decimated to this interval, s (a multiple of the scenario's dt);
        ``None`` keeps metrics only.
    """

    scenario: Scenario
    controllers: tuple[str, ...] = ("smc", "ntsmc", "fls-ftsmc")
    runs: int = 1000
    seed: int = 0
    trajectory_every: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "controllers", tuple(self.controllers))
        if not self.controllers:
            raise CampaignError("--controllers must name at least one controller")
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise CampaignError(
                    f"--controllers must be among {sorted(CONTROLLERS)}, got {name!r}"
                )
        if len(set(self.controllers)) != len(self.controllers):
            raise CampaignError(f"--controllers lists a law twice: {list(self.controllers)}")
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise CampaignError(f"--runs must be an integer >= 1, got {self.runs!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise CampaignError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if self.trajectory_every is not None:
            every = self.trajectory_every / self.scenario.dt
            if not (
                math.isfinite(every) and every >= 1.0 - 1e-9 and abs(every - round(every)) < 1e-6
            ):
                raise CampaignError(
                    "--trajectory-every must be a positive multiple of simulation.dt "
                    f"({self.scenario.dt!r} s), got {self.trajectory_every!r}"
                )

    @property
    def every(self) -> int:
        """Controller samples between kept trajectory rows (0 = metrics only)."""
        if self.trajectory_every is None:
            return 0
        return round(self.trajectory_every / self.scenario.dt)

    def identity(self) -> dict[str, Any]:
        """The manifest entries that define the campaign."""
        toml = self.scenario.to_toml()
        return {
            "format": FORMAT,
            "scenario_name": self.scenario.name,
            "scenario_sha256": scenario_digest(toml),
            "scenario": toml,
            "controllers": list(self.controllers),
            "runs": self.runs,
            "seed": self.seed,
            "trajectory_every": self.trajectory_every,
        }


# ----------------------------------------------------------------- one task


@dataclass(frozen=True)
class ChunkOutput:
    """What a task returns: the part's table and, if kept, its trajectories."""

    controller: str
    chunk: int
    table: pd.DataFrame
    trajectories: xr.Dataset | None


@functools.lru_cache(maxsize=8)
def _scenario(toml_text: str) -> Scenario:
    return Scenario.from_toml(toml_text)


def simulate_chunk(
    scenario: Scenario | str,
    controller: str,
    *,
    seed: int,
    start: int,
    stop: int,
    chunk: int = 0,
    every: int = 0,
    parallel: bool = True,
    draws: Draws | None = None,
) -> ChunkOutput:
    """Simulate runs ``start .. stop - 1`` of one controller: one part of the table.

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or its TOML text (what Dask tasks carry).
    controller : str
        Law name.
    seed, start, stop : int
        Root seed and run range.
    chunk : int
        Chunk index (recorded in the output).
    every : int
        Keep every ``every``-th controller sample of :data:`TRAJECTORY_CHANNELS`; 0 = none.
    parallel : bool
        Spread the runs over the cores (in-process) or run on the calling thread (Dask).
    draws : Draws, optional
        The chunk's draws, if already drawn (shared by the controllers of a chunk).

    Returns
    -------
    ChunkOutput
    """
    sc = _scenario(scenario) if isinstance(scenario, str) else scenario
    law = sc.law(controller)
    d = draws if draws is not None else draw(sc, seed=seed, start=start, stop=stop)
    save = Trajectories(every) if every > 0 else MetricsOnly()
    out = simulate_draws(sc, law, d, save=save, parallel=parallel)
    n = stop - start
    columns: dict[str, Any] = {
        "controller": np.full(n, controller, dtype=object),
        "run": d.runs,
        "status": np.array([_STATUS_NAMES[int(s)] for s in out.status], dtype=object),
        "steps": out.steps,
        **d.columns(),
        **{
            k: np.broadcast_to(np.asarray(v, dtype=np.float64), (n,))
            for k, v in out.metrics.items()
        },
    }
    table = pd.DataFrame(columns)
    trajectories = None
    if every > 0:
        import xarray as xr

        idx = [CHANNELS.index(name) for name in TRAJECTORY_CHANNELS]
        data = out.trajectories[:, :, idx].astype(np.float32)
        trajectories = xr.Dataset(
            {name: (("run", "time"), data[:, :, k]) for k, name in enumerate(TRAJECTORY_CHANNELS)},
            coords={"run": d.runs.astype(np.int32), "time": out.t},
            attrs={"controller": controller, "scenario": sc.name},
        )
    return ChunkOutput(controller, chunk, table, trajectories)


# ----------------------------------------------------------------- executors


@dataclass(frozen=True)
class InProcess:
    """Run the tasks in this process, each over all cores (the compiled batch kernel)."""


@dataclass(frozen=True)
class DaskLocal:
    """Start a ``dask.distributed.LocalCluster`` of ``workers`` single-threaded processes."""

    workers: int

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise CampaignError(f"--workers must be an integer >= 1, got {self.workers!r}")


@dataclass(frozen=True)
class DaskScheduler:
    """Use the existing Dask cluster whose scheduler listens at ``address``."""

    address: str

    def __post_init__(self) -> None:
        if not self.address:
            raise CampaignError("--scheduler must be an address such as tcp://host:8786")


Executor = InProcess | DaskLocal | DaskScheduler


@dataclass(frozen=True)
class _Task:
    controller: str
    chunk: int
    start: int
    stop: int


def _in_process(spec: CampaignSpec, tasks: list[_Task]) -> Generator[ChunkOutput, None, None]:
    by_chunk: dict[int, list[_Task]] = {}
    for t in tasks:
        by_chunk.setdefault(t.chunk, []).append(t)
    for chunk, group in by_chunk.items():
        d = draw(spec.scenario, seed=spec.seed, start=group[0].start, stop=group[0].stop)
        for t in group:
            yield simulate_chunk(
                spec.scenario, t.controller, seed=spec.seed, start=t.start, stop=t.stop,
                chunk=chunk, every=spec.every, draws=d,
            )  # fmt: skip


def _on_dask(
    spec: CampaignSpec, tasks: list[_Task], executor: Executor
) -> Generator[ChunkOutput, None, None]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise CampaignError(f"Dask is not installed: {exc}") from None

    cluster = None
    try:
        if isinstance(executor, DaskLocal):
            cluster = LocalCluster(
                n_workers=executor.workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=40,
            )  # fmt: skip
            client = Client(cluster)
        else:
            assert isinstance(executor, DaskScheduler)
            try:
                client = Client(executor.address, timeout=10)
            except (OSError, TimeoutError) as exc:
                raise CampaignError(
                    f"--scheduler: cannot connect to {executor.address!r}: {exc}"
                ) from None
    except OSError as exc:
        raise CampaignError(f"--workers: cannot start a local Dask cluster: {exc}") from None
    try:
        toml = spec.scenario.to_toml()
        campaign_id = uuid.uuid4().hex  # task keys unique to this call on a shared cluster
        futures = []
        for t in tasks:
            key = f"stratoship-{campaign_id}-{t.controller}-{t.chunk}"
            future = client.submit(
                simulate_chunk, toml, t.controller, seed=spec.seed, start=t.start, stop=t.stop,
                chunk=t.chunk, every=spec.every, parallel=False, key=key, retries=2, pure=False,
            )  # fmt: skip
            futures.append(future)
        for future in as_completed(futures):
            result: ChunkOutput = future.result()
            future.release()
            yield result
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------- the campaign


@dataclass(frozen=True)
class CampaignOutcome:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    store : CampaignStore
    manifest : dict
    simulated_runs : int
        Controller-runs simulated by this call (0 if the campaign was already complete).
    simulation_seconds : float
        Wall time of the simulation phase of this call, s.
    run_steps : int
        Controller-runs times steps simulated by this call.
    written : list of pathlib.Path
        Summary and plot files written by this call.
    resumed_runs : int
        Controller-runs found already done in the directory (a resumed campaign).
    """

    store: CampaignStore
    manifest: dict[str, Any]
    simulated_runs: int
    simulation_seconds: float
    run_steps: int
    written: list[Path] = field(default_factory=list)
    resumed_runs: int = 0


def _write_netcdf(ds: xr.Dataset, path: Path) -> None:
    ds.to_netcdf(path, engine="scipy")


def default_chunk_size(runs: int) -> int:
    """Runs per task: about four chunks of 100 to 1,000 runs (fewer for a small campaign).

    A chunk has a fixed cost (a Parquet part, the derived metrics, a kernel launch), so
    small chunks show in the cost per run (eight chunks of 128 runs made a 1,000-run
    campaign cost 1.19 times the 10,000-run one per run, measured); above 1,000 runs a
    chunk holds more memory and resumes coarser without running faster. The
    size is rounded to whole lane groups of the engine (:data:`stratoship.engine.LANES` runs
    simulated in lockstep), so a chunk leaves no run to simulate alone.
    """
    size = max(100, min(1000, math.ceil(runs / 4)))
    size = -(-size // LANES) * LANES
    return max(1, min(runs, size))


def _progress(enabled: bool, total: int, completed: int) -> Any:
    if not enabled:
        return None
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    class _Rate(TextColumn):
        def render(self, task: Any) -> Any:
            from rich.text import Text

            speed = task.finished_speed or task.speed
            return Text(f"{speed:,.0f} runs/s" if speed else "- runs/s")

    progress = Progress(
        TextColumn("[bold]campaign"), BarColumn(), MofNCompleteColumn(), _Rate(""),
        TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
        console=Console(file=sys.stdout), transient=False,
    )  # fmt: skip
    progress.start()
    progress.add_task("runs", total=total, completed=completed)
    return progress


def run_campaign(
    spec: CampaignSpec,
    out: str | Path,
    *,
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: bool = False,
) -> CampaignOutcome:
    """Run (or resume) a campaign into the directory ``out``.

    Parameters
    ----------
    spec : CampaignSpec
    out : str or pathlib.Path
        Campaign directory (created if needed; see :mod:`stratoship.campaign.store`).
    executor : InProcess, DaskLocal or DaskScheduler, optional
        Where the tasks run (default :class:`InProcess`).
    chunk_size : int, optional
        Runs per task for a new campaign (default :func:`default_chunk_size`); a resumed
        campaign keeps the one in its manifest. It never changes the results.
    progress : bool
        Show a live progress bar (rich) on stdout.

    Returns
    -------
    CampaignOutcome

    Raises
    ------
    CampaignError
        If the directory cannot be used (unwritable, full, another campaign) or a draw is
        invalid.
    """
    from stratoship.campaign.report import write_report

    executor = InProcess() if executor is None else executor
    if chunk_size is not None and (
        isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1
    ):
        raise CampaignError(f"--chunk-size must be an integer >= 1, got {chunk_size!r}")
    store = CampaignStore(Path(out))
    manifest = store.prepare(spec.identity(), chunk_size or default_chunk_size(spec.runs))
    size = int(manifest["chunk_size"])
    n_chunks = math.ceil(spec.runs / size)
    keep = spec.every > 0
    all_tasks = [
        _Task(law, c, c * size, min(spec.runs, (c + 1) * size))
        for c in range(n_chunks)
        for law in spec.controllers
    ]
    todo = [t for t in all_tasks if not store.done(t.controller, t.chunk, trajectories=keep)]
    if not todo and manifest.get("complete"):
        total = spec.runs * len(spec.controllers)
        return CampaignOutcome(store, manifest, 0, 0.0, 0, resumed_runs=total)
    if todo and manifest.get("complete"):
        manifest = {**manifest, "complete": False}
        store.write_manifest(manifest)

    total = spec.runs * len(spec.controllers)
    done_runs = total - sum(t.stop - t.start for t in todo)
    bar = _progress(progress, total, done_runs)
    t0 = time.perf_counter()
    simulated = 0
    outputs: Generator[ChunkOutput, None, None] = (
        _in_process(spec, todo) if isinstance(executor, InProcess)
        else _on_dask(spec, todo, executor)
    )  # fmt: skip
    try:
        for output in outputs:
            if output.trajectories is not None:
                store.write_trajectories(
                    output.controller, output.chunk,
                    functools.partial(_write_netcdf, output.trajectories),
                )  # fmt: skip
            store.write_part(output.controller, output.chunk, output.table)
            simulated += len(output.table)
            if bar is not None:
                bar.advance(bar.task_ids[0], len(output.table))
    except ValueError as exc:
        if isinstance(exc, CampaignError):
            raise
        raise CampaignError(str(exc)) from None
    finally:
        outputs.close()  # on an error: shut the Dask client and cluster down now
        if bar is not None:
            bar.stop()
    seconds = time.perf_counter() - t0
    try:
        written = write_report(spec, store)
    except OSError as exc:
        raise CampaignError(
            f"cannot write the summary or plots in {str(store.root)!r}: {exc.strerror or exc}"
        ) from None
    manifest = {**manifest, "complete": True}
    store.write_manifest(manifest)
    return CampaignOutcome(
        store, manifest, simulated, seconds, simulated * spec.scenario.n_steps, written,
        resumed_runs=done_runs,
    )  # fmt: skip
