"""The one verb: simulate a scenario, one run or a batch, through the compiled engine."""

from __future__ import annotations

import dataclasses

import numpy as np

from stratoship.bounds import require_batch_memory
from stratoship.control.base import ControlLaw
from stratoship.engine import METRIC_NAMES, SavePolicy, Trajectories, run_batch
from stratoship.engine.config import ACTUATOR_METRICS
from stratoship.guidance import VANE_MIN_WIND, WatchCircle
from stratoship.metrics import derived
from stratoship.reference import field_sample
from stratoship.result import BatchResult
from stratoship.scenario import Scenario
from stratoship.uncertainty import Draws, draw_runs

__all__ = ["draw", "draw_plants", "simulate", "simulate_draws"]


def draw(
    scenario: Scenario, *, seed: int, start: int = 0, stop: int, nominal: bool = False
) -> Draws:
    """Draw runs ``start .. stop - 1`` of a scenario: airship, initial state and target.

    Run ``i`` draws from the ``i``-th child of ``SeedSequence(seed)`` (see
    :mod:`stratoship.uncertainty`), so a run is the same whatever the batch or chunk.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Root seed (>= 0).
    start, stop : int
        Run indices, ``0 <= start < stop``.
    nominal : bool
        If true, every run gets the nominal values (no uncertainty, no dispersion).

    Returns
    -------
    Draws
        With a watch circle that starts its runs weathervaned
        (:attr:`stratoship.guidance.WatchCircle.start_into_wind`), each run's initial and
        target heading point into the wind at its start point at ``t = 0``.
    """
    draws = draw_runs(
        scenario.uncertainty_model, scenario.uncertainty, scenario.params, scenario.eta0,
        scenario.nu0, scenario.eta_d, seed=seed, start=start, stop=stop, nominal_only=nominal,
    )  # fmt: skip
    ref = scenario.reference
    if isinstance(ref, WatchCircle) and ref.start_into_wind:
        draws = _weathervaned(scenario, draws)
    return draws


def _weathervaned(scenario: Scenario, draws: Draws) -> Draws:
    """The draws with each run's initial and target heading into the wind it meets at its
    start point at ``t = 0``: the uniform parts and its field (the engine's, drawn from the
    same streams), without turbulence; kept where that wind is below ``VANE_MIN_WIND``."""
    wind = scenario.wind
    w = np.tile(wind.table(np.zeros(1))[0, 0:2], (draws.runs.shape[0], 1))
    if wind.field is not None:
        fields, grid = wind.field.draw(draws.seed, draws.runs)
        for n in range(draws.runs.shape[0]):
            w[n] += field_sample(fields[n], grid, 0.0, draws.eta0[n, 0], draws.eta0[n, 1])[0]
    eta0 = draws.eta0.copy()
    eta_d = draws.eta_d.copy()
    speed = np.hypot(w[:, 0], w[:, 1])
    into = np.arctan2(-w[:, 1], -w[:, 0])
    eta0[:, 2] = np.where(speed >= VANE_MIN_WIND, into, eta0[:, 2])
    eta_d[:, 2] = np.where(speed >= VANE_MIN_WIND, into, eta_d[:, 2])
    return dataclasses.replace(draws, eta0=eta0, eta_d=eta_d)


def draw_plants(scenario: Scenario, *, runs: int, seed: int, nominal: bool = False) -> np.ndarray:
    """The true airship of each of runs ``0 .. runs - 1`` (see :func:`draw`).

    Returns
    -------
    numpy.ndarray, shape (runs, 9)
        Parameters in the order of :data:`stratoship.params.PARAM_NAMES`.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    return draw(scenario, seed=seed, stop=runs, nominal=nominal).params


def simulate(
    scenario: Scenario,
    *,
    controller: str | ControlLaw | None = None,
    runs: int = 1,
    seed: int = 0,
    nominal: bool = False,
    save: SavePolicy | None = None,
) -> BatchResult:
    """Simulate ``runs`` perturbed airships of a scenario under one control law.

    Parameters
    ----------
    scenario : Scenario
    controller : str or ControlLaw, optional
        A law name (its gains from the scenario) or a law object; default the scenario's.
    runs : int
        Batch size (>= 1); run ``i`` uses the ``i``-th spawned seed stream.
    seed : int
        Root seed of the draws (parameters, and the initial state and target if the
        scenario disperses them).
    nominal : bool
        Switch the uncertainty off.
    save : SavePolicy, optional
        What to keep. Default: every signal at the scenario's output interval
        (``Trajectories(every=scenario.keep_every)``: every sample unless the scenario
        sets ``output_every``, its file's ``[output] every``; the station presets keep one
        row per 10 s).

    Returns
    -------
    BatchResult
        ``result[0]`` is run 0 as a :class:`stratoship.result.SimulationResult`.
    """
    law = controller if isinstance(controller, ControlLaw) else scenario.law(controller)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    if save is None:
        save = Trajectories(every=scenario.keep_every)
    keep = getattr(save, "runs", None)
    require_batch_memory(runs=runs, n_steps=scenario.n_steps, substeps=scenario.substeps,
                         every=save.every,
                         kept=None if keep is None else len(keep))  # fmt: skip
    draws = draw(scenario, seed=seed, stop=runs, nominal=nominal)
    return simulate_draws(scenario, law, draws, save=save)


def simulate_draws(
    scenario: Scenario,
    law: ControlLaw,
    draws: Draws,
    *,
    save: SavePolicy | None = None,
    parallel: bool = True,
) -> BatchResult:
    """Simulate given draws of a scenario under one law: the engine plus derived metrics.

    The step :func:`simulate` and the campaign chunks share.

    Parameters
    ----------
    scenario : Scenario
    law : ControlLaw
    draws : Draws
        The runs' airships, initial states and targets (:func:`draw`).
    save : SavePolicy, optional
        What to keep (default: as :func:`simulate`'s, the scenario's output interval).
    parallel : bool
        Spread the runs over the cores (default) or run them on the calling thread.

    Returns
    -------
    BatchResult
    """
    if save is None:
        save = Trajectories(every=scenario.keep_every)
    out = run_batch(
        plant=draws.params,
        nominal=scenario.params,
        controller=law,
        aero=scenario.aero,
        disturbance=scenario.disturbance,
        eta0=draws.eta0,
        nu0=draws.nu0,
        eta_d=draws.eta_d,
        rho=scenario.rho,
        duration=scenario.duration,
        dt=scenario.dt,
        substeps=scenario.substeps,
        wind=scenario.wind,
        limits=scenario.limits,
        tolerances=scenario.tolerances,
        save=save,
        parallel=parallel,
        reference=scenario.reference,
        origin=scenario.eta_d,
        start=(*scenario.eta0, *scenario.nu0),
        seed=draws.seed,
        runs=draws.runs,
        actuators=scenario.actuators,
    )
    keep = getattr(save, "runs", None) if save is not None and save.every > 0 else None
    metrics = {name: out.metrics[:, j].copy() for j, name in enumerate(METRIC_NAMES)}
    extra = derived(metrics, law, tolerances=scenario.tolerances)
    metrics.update({k: np.asarray(v, dtype=np.float64) for k, v in extra.items()})
    if out.actuator_metrics is not None:  # a scenario with actuators: their metrics too
        for j, name in enumerate(ACTUATOR_METRICS):
            metrics[name] = out.actuator_metrics[:, j].copy()
    return BatchResult(
        t=out.t,
        trajectories=out.trajectories,
        metrics=metrics,
        status=out.status,
        steps=out.steps,
        params=draws.params,
        controller=law.name,
        eta0=draws.eta0,
        eta_d=draws.eta_d,
        runs=draws.runs,
        kept=None if keep is None else np.asarray(keep, dtype=np.int64),
        channels=out.channels,
    )
