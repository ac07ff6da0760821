"""Station keeping's speed against issue 11's targets, in one run.

Run: ``python benchmarks/bench_station.py [--hours H] [--laws pid,backstepping]`` (from the
repository, its venv active).

* **One 24 h run** (``station-calm``, dt 0.1 s: 864,000 steps, haps20 and its three
  propellers, metrics only) per law, against the target of 0.5 s; and the same run
  without the propellers (the law's force straight to the hull), to show what the
  actuator path costs.
* **The default study** (``stratoship study station-keeping``: 100 runs, every law, the
  three station presets): its time estimated from a batch of ``--sample-runs`` runs of
  each law and preset over ``--hours`` (default 32 runs, two lane groups of 16 so that
  both cores of this machine work as in the study, over the first 1 h of the day), against
  the target of 10 minutes. Each law is compiled or loaded at 16 lanes before it is
  timed. ``station-ble`` needs the ``ble`` extra; without it, it is left out and said.

The ratios are time / target: above 1 the target is missed by that factor.
"""

from __future__ import annotations

import argparse
import os
import time

from stratoship import MetricsOnly, Scenario, scenario_preset, simulate
from stratoship.control.registry import BUILTIN_LAWS

#: Issue 11: a 24 h run in 0.5 s, the default study in 10 minutes.
RUN_TARGET_S = 0.5
STUDY_TARGET_S = 600.0
STUDY_RUNS = 100
PRESETS = ("station-calm", "station-windy", "station-ble")


def _seconds(sc: Scenario, law: str, runs: int) -> float:
    """Wall time of ``simulate`` (metrics only)."""
    t0 = time.perf_counter()
    simulate(sc, controller=law, runs=runs, save=MetricsOnly())
    return time.perf_counter() - t0


def main() -> None:
    laws_all = [n for n in BUILTIN_LAWS if n != "none"]
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hours", type=float, default=1.0, help="horizon of the study sample")
    parser.add_argument("--laws", default=",".join(laws_all), help="comma-separated laws")
    parser.add_argument("--sample-runs", type=int, default=32, help="runs of the study sample")
    args = parser.parse_args()
    if args.sample_runs < 1:
        parser.error(f"--sample-runs must be >= 1, got {args.sample_runs}")
    if not args.hours > 0.0:
        parser.error(f"--hours must be > 0, got {args.hours}")
    laws = [n.strip() for n in args.laws.split(",") if n.strip()]
    print(f"{os.cpu_count()} cores; targets: 24 h run <= {RUN_TARGET_S} s, "
          f"default study <= {STUDY_TARGET_S / 60:.0f} min")  # fmt: skip

    calm = scenario_preset("station-calm")
    bare = calm.with_changes(actuators=None)
    print("\none 24 h station-calm run (864,000 steps), metrics only:")
    for law in laws:
        for sc in (calm.with_changes(duration=10.0), bare.with_changes(duration=10.0)):
            simulate(sc, controller=law, runs=1, save=MetricsOnly())  # compile or load
        with_act = _seconds(calm, law, 1)
        without = _seconds(bare, law, 1)
        per_step = with_act / calm.n_steps * 1e6
        print(f"  {law:15s} {with_act:6.2f} s ({per_step:5.2f} us/step, "
              f"{with_act / RUN_TARGET_S:5.1f} x the target); without the propellers "
              f"{without:5.2f} s")  # fmt: skip

    print(f"\nthe default study ({STUDY_RUNS} runs x {len(laws)} laws x 3 presets), "
          f"estimated from {args.sample_runs} runs of {args.hours:g} h each:")  # fmt: skip
    total = 0.0
    for name in PRESETS:
        try:
            sc = scenario_preset(name)
            sc = sc.with_changes(duration=args.hours * 3600.0)
            for law in laws:  # compile or load each law at 16 lanes, outside the timing
                simulate(sc.with_changes(duration=10.0), controller=law, runs=16,
                         save=MetricsOnly())  # fmt: skip
        except Exception as exc:  # the ble extra missing
            print(f"  {name}: left out ({type(exc).__name__}: {exc})")
            continue
        seconds = 0.0
        for law in laws:
            seconds += _seconds(sc, law, args.sample_runs)
        scaled = seconds * (STUDY_RUNS / args.sample_runs) * (24.0 / args.hours)
        total += scaled
        print(f"  {name:14s} {seconds:6.1f} s for {args.sample_runs} runs x {len(laws)} laws -> "
              f"{scaled / 60:6.1f} min at 100 runs of 24 h")  # fmt: skip
    print(f"  estimated study: {total / 60:.1f} min ({total / STUDY_TARGET_S:.1f} x the target)")


if __name__ == "__main__":
    main()
