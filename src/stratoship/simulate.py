"""The one verb: simulate a scenario, one run or a batch, through the compiled engine."""

from __future__ import annotations

import numpy as np

from stratoship.control import Controller
from stratoship.engine import METRIC_NAMES, SavePolicy, run_batch
from stratoship.metrics import derived
from stratoship.result import BatchResult
from stratoship.scenario import Scenario

__all__ = ["draw_plants", "simulate"]


def draw_plants(scenario: Scenario, *, runs: int, seed: int, nominal: bool = False) -> np.ndarray:
    """The true airship of each run: the nominal parameters with the scenario's uncertainty.

    Run ``i`` draws from the ``i``-th child of ``SeedSequence(seed)``, so a run is the
    same whatever the batch size.

    Parameters
    ----------
    scenario : Scenario
    runs : int
        Number of runs (>= 1).
    seed : int
        Root seed (>= 0).
    nominal : bool
        If true, every run gets the nominal parameters (no uncertainty).

    Returns
    -------
    numpy.ndarray, shape (runs, 9)
        Parameters in the order of :data:`stratoship.params.PARAM_NAMES`.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    base = scenario.params
    if nominal or scenario.uncertainty == 0.0:
        return np.tile(base.to_array(), (runs, 1))
    children = np.random.SeedSequence(seed).spawn(runs)
    return np.array(
        [
            base.perturbed(np.random.default_rng(c), scenario.uncertainty).to_array()
            for c in children
        ]
    )


def simulate(
    scenario: Scenario,
    *,
    controller: str | Controller | None = None,
    runs: int = 1,
    seed: int = 0,
    nominal: bool = False,
    save: SavePolicy | None = None,
) -> BatchResult:
    """Simulate ``runs`` perturbed airships of a scenario under one control law.

    Parameters
    ----------
    scenario : Scenario
    controller : str or Controller, optional
        A law name (its gains from the scenario) or a law object; default the scenario's.
    runs : int
        Batch size (>= 1); run ``i`` uses the ``i``-th spawned seed stream.
    seed : int
        Root seed of the parameter draws.
    nominal : bool
        Switch the parameter uncertainty off.
    save : SavePolicy, optional
        What to keep (default: every sample of every signal).

    Returns
    -------
    BatchResult
        ``result[0]`` is run 0 as a :class:`stratoship.result.SimulationResult`.
    """
    law = controller if isinstance(controller, Controller) else scenario.law(controller)
    plants = draw_plants(scenario, runs=runs, seed=seed, nominal=nominal)
    out = run_batch(
        plant=plants,
        nominal=scenario.params,
        controller=law,
        aero=scenario.aero,
        disturbance=scenario.disturbance,
        eta0=scenario.eta0,
        nu0=scenario.nu0,
        eta_d=scenario.eta_d,
        rho=scenario.rho,
        duration=scenario.duration,
        dt=scenario.dt,
        substeps=scenario.substeps,
        wind=scenario.wind,
        limits=scenario.limits,
        tolerances=scenario.tolerances,
        save=save,
    )
    metrics = {name: out.metrics[:, j].copy() for j, name in enumerate(METRIC_NAMES)}
    extra = derived(metrics, law, tolerances=scenario.tolerances)
    metrics.update({k: np.asarray(v, dtype=np.float64) for k, v in extra.items()})
    return BatchResult(
        t=out.t,
        trajectories=out.trajectories,
        metrics=metrics,
        status=out.status,
        steps=out.steps,
        params=plants,
        controller=law.name,
        eta0=np.tile(np.asarray(scenario.eta0), (runs, 1)),
        eta_d=np.tile(np.asarray(scenario.eta_d), (runs, 1)),
        runs=np.arange(runs, dtype=np.int64),
    )
