"""stratoship: positioning and station-keeping control of stratospheric airships.

The paper's system (Yang 2019): the 3-DOF horizontal airship model, SMC, NTSMC and the
FLS-FTSMC, simulated by one compiled engine for a single run or a batch of runs.
"""

from __future__ import annotations

from stratoship.control import (
    CONTROLLERS,
    FLSFTSMC,
    NTSMC,
    SMC,
    Controller,
    FuzzyApproximator,
    NoControl,
)
from stratoship.disturbances import Disturbance, DisturbanceTerm
from stratoship.engine import (
    CHANNELS,
    METRIC_NAMES,
    Limits,
    MetricsOnly,
    Status,
    Tolerances,
    Trajectories,
    run_batch,
)
from stratoship.model import DefaultAero, NoAero, TabulatedAero
from stratoship.params import AirshipParams, preset
from stratoship.result import BatchResult, SimulationResult
from stratoship.scenario import Scenario, ScenarioError, scenario_preset
from stratoship.simulate import simulate

__version__ = "0.1.0"

__all__ = [
    "CHANNELS",
    "CONTROLLERS",
    "FLSFTSMC",
    "METRIC_NAMES",
    "NTSMC",
    "SMC",
    "AirshipParams",
    "BatchResult",
    "Controller",
    "DefaultAero",
    "Disturbance",
    "DisturbanceTerm",
    "FuzzyApproximator",
    "Limits",
    "MetricsOnly",
    "NoAero",
    "NoControl",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "Status",
    "TabulatedAero",
    "Tolerances",
    "Trajectories",
    "__version__",
    "preset",
    "run_batch",
    "scenario_preset",
    "simulate",
]
