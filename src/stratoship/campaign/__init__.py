"""Robustness campaigns: thousands of perturbed runs per controller, in-process or on Dask.

>>> from stratoship.campaign import CampaignSpec, run_campaign
>>> from stratoship import scenario_preset
>>> spec = CampaignSpec(scenario_preset("yang2019"), ("smc", "fls-ftsmc"), runs=1000)
>>> outcome = run_campaign(spec, "campaign")          # doctest: +SKIP
>>> table = outcome.store.read_table()                # or pandas.read_parquet("campaign/runs")

See :mod:`stratoship.campaign.runner` (execution), :mod:`stratoship.campaign.store` (the
directory, atomic parts, resume) and :mod:`stratoship.campaign.report` (summary, plots).
"""

from __future__ import annotations

from stratoship.campaign.report import SUMMARY_METRICS, load_trajectories, summarize
from stratoship.campaign.runner import (
    TRAJECTORY_CHANNELS,
    CampaignOutcome,
    CampaignSpec,
    DaskLocal,
    DaskScheduler,
    Executor,
    InProcess,
    default_chunk_size,
    run_campaign,
    simulate_chunk,
)
from stratoship.campaign.store import CampaignError, CampaignStore

__all__ = [
    "SUMMARY_METRICS",
    "TRAJECTORY_CHANNELS",
    "CampaignError",
    "CampaignOutcome",
    "CampaignSpec",
    "CampaignStore",
    "DaskLocal",
    "DaskScheduler",
    "Executor",
    "InProcess",
    "default_chunk_size",
    "load_trajectories",
    "run_campaign",
    "simulate_chunk",
    "summarize",
]
