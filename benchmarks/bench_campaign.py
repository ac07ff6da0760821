"""Campaign speed and memory: the whole ``stratoship campaign`` command, scaling, peak memory.

Run: ``python benchmarks/bench_campaign.py``. Prints, in one run:

* a 10,000-run yang2019 FLS-FTSMC campaign (metrics only): whole-command wall time (a
  fresh process, numba's cache warm), the simulation phase, and run-steps per second;
* the ratio of the NumPy reference path to the compiled campaign, per run (the reference
  is timed over a shorter horizon and scaled by the number of steps: it costs the same
  per step at any horizon);
* the scaling over N = 100, 1,000, 10,000 runs (simulation phase, in-process): the cost
  per run relative to N = 10,000 (linear within 20 % means 0.8 .. 1.2);
* the peak resident memory of a 100,000-run metrics-only campaign, beside a 10,000-run one
  (the same horizon: metrics-only memory does not depend on the horizon, so a 3 s horizon
  keeps this part short).

``--quick`` divides every N by 10 (a smoke test of the script, not the figures).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stratoship import scenario_preset
from stratoship.campaign import CampaignSpec, run_campaign
from stratoship.params import AirshipParams
from stratoship.reference import simulate_reference
from stratoship.simulate import draw_plants

_PEAK_RSS = """
import resource, subprocess, sys
subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def _command(*args: str) -> list[str]:
    return [sys.executable, "-m", "stratoship", "campaign", *args]


def _whole(n: int, out: Path) -> tuple[float, float, float]:
    """Whole-command seconds, and the simulation seconds and run-steps/s it printed."""
    t0 = time.perf_counter()
    done = subprocess.run(
        _command("--controllers", "fls-ftsmc", "--runs", str(n), "--out", str(out)),
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    whole = time.perf_counter() - t0
    match = re.search(r"in ([0-9.]+) s \(([0-9.e+]+) run-steps/s\)", done.stdout)
    if match is None:
        raise RuntimeError(f"unexpected output: {done.stdout!r}")
    return whole, float(match.group(1)), float(match.group(2))


def _peak_rss_mib(n: int, scenario: Path, out: Path) -> float:
    cmd = _command("--scenario", str(scenario), "--controllers", "fls-ftsmc", "--runs", str(n),
                   "--out", str(out), "--quiet")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", _PEAK_RSS, *cmd], check=True,
                          capture_output=True, text=True)  # fmt: skip
    return int(done.stdout.strip()) / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="N / 10 everywhere")
    args = parser.parse_args()
    div = 10 if args.quick else 1
    sc = scenario_preset("yang2019")
    print(f"yang2019, FLS-FTSMC, {sc.n_steps} steps of {sc.dt} s per run, {os.cpu_count()} cores")

    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        _whole(16, tmp / "warm")  # numba's cache warm, as a user's second command

        n = 10_000 // div
        whole, sim, rate = _whole(n, tmp / "big")
        steps = n * sc.n_steps
        print(
            f"{n}-run campaign, whole command : {whole:6.2f} s  "
            f"({steps / whole:.3g} run-steps/s; target <= 20 s, >= 1.5e7)"
        )
        print(f"  of which simulation phase     : {sim:6.2f} s  ({rate:.3g} run-steps/s)")

        short = sc.with_changes(duration=30.0)
        plant = AirshipParams.from_array(draw_plants(short, runs=1, seed=0)[0])
        t0 = time.perf_counter()
        simulate_reference(
            plant=plant, nominal=short.params, controller=short.law("fls-ftsmc"), aero=short.aero,
            disturbance=short.disturbance, eta0=short.eta0, nu0=short.nu0, eta_d=short.eta_d,
            rho=short.rho, duration=short.duration, dt=short.dt,
        )  # fmt: skip
        ref_run = (time.perf_counter() - t0) * sc.n_steps / short.n_steps
        print(
            f"NumPy reference, one 300 s run : {ref_run:6.1f} s (timed over 30 s, scaled); "
            f"ratio to the campaign per run: {ref_run / (whole / n):,.0f} x"
        )

        run_campaign(CampaignSpec(sc, ("fls-ftsmc",), runs=2), tmp / "warm-in-process")
        # The VM's speed drifts by up to +-30 % over minutes: the sizes are measured in turn,
        # three rounds of (N = 100 three times, N = 1,000 once) with the 10,000-run one in the
        # middle round, and the best of each kept (a 100-run campaign takes half a second,
        # short enough to land in a slow spell whole); 10,000 also has the whole command's
        # simulation phase above. The same seed every time: a repeat simulates the same runs.
        sizes = (100 // div, 1_000 // div, 10_000 // div)
        costs: dict[int, list[float]] = {m: [] for m in sizes}
        for rnd in range(3):
            for m, repeats in zip(sizes, (3, 1, 1 if rnd == 1 else 0), strict=True):
                for rep in range(repeats):
                    outcome = run_campaign(
                        CampaignSpec(sc, ("fls-ftsmc",), runs=m, seed=10),
                        tmp / f"scale-{m}-{rnd}-{rep}",
                    )
                    costs[m].append(outcome.simulation_seconds / m)
        per_run = {m: min(c) for m, c in costs.items()}
        per_run[n] = min(per_run[n], sim / n)
        ref = per_run[10_000 // div]
        print("scaling (simulation phase, in-process, best of 9 / 3 / 2, measured in turn):")
        for m, cost in per_run.items():
            print(
                f"  N = {m:>6}: {cost * 1e3:6.2f} ms/run  ({cost / ref:4.2f} x the N = 10,000 cost)"
            )

        scenario = tmp / "short.toml"
        scenario.write_text(sc.with_changes(duration=3.0).to_toml())
        small = _peak_rss_mib(10_000 // div, scenario, tmp / "mem-small")
        big = _peak_rss_mib(100_000 // div, scenario, tmp / "mem-big")
        print(
            f"peak memory, metrics only, 3 s horizon: {10_000 // div} runs {small:6.0f} MiB, "
            f"{100_000 // div} runs {big:6.0f} MiB (target <= 1024 MiB)"
        )


if __name__ == "__main__":
    main()
