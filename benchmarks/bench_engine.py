"""Engine speed: compiled kernel vs the plain NumPy reference path, and batch cost.

Run: ``python benchmarks/bench_engine.py``. Prints, in one run:

* one 300 s yang2019 FLS-FTSMC run in the compiled engine (after compilation) and the same
  run in the NumPy reference path, and their ratio;
* the per-run cost inside a 1,000-run yang2019 batch (metrics only, all cores);
* ``stratoship simulate`` from a cold process with numba's cache warm.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

from stratoship import MetricsOnly, scenario_preset, simulate
from stratoship.engine import Trajectories, run_batch
from stratoship.params import AirshipParams
from stratoship.reference import simulate_reference
from stratoship.simulate import draw_plants


def best_of(fn: object, repeat: int) -> float:
    """Best wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=1000, help="batch size")
    parser.add_argument("--controller", default="fls-ftsmc")
    args = parser.parse_args()

    sc = scenario_preset("yang2019")
    law = sc.law(args.controller)
    print(f"yang2019, {args.controller}, {sc.n_steps} steps of {sc.dt} s, {os.cpu_count()} cores")

    t0 = time.perf_counter()
    simulate(sc, controller=args.controller)
    print(f"first call (compile or load cache): {time.perf_counter() - t0:.2f} s")
    plant = AirshipParams.from_array(draw_plants(sc, runs=1, seed=0)[0])

    def engine_run() -> None:
        run_batch(
            plant=[plant], nominal=sc.params, controller=law, aero=sc.aero,
            disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d, rho=sc.rho,
            duration=sc.duration, dt=sc.dt, substeps=sc.substeps, wind=sc.wind,
            limits=sc.limits, tolerances=sc.tolerances, save=Trajectories(),
        )  # fmt: skip

    one = best_of(engine_run, 25)  # best of many: this VM has slow spells of +-30 %
    whole = best_of(lambda: simulate(sc, controller=args.controller), 10)
    t0 = time.perf_counter()
    simulate_reference(
        plant=plant, nominal=sc.params, controller=law, aero=sc.aero,
        disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d, rho=sc.rho,
        duration=sc.duration, dt=sc.dt,
    )  # fmt: skip
    ref = time.perf_counter() - t0
    print(f"one run, compiled engine : {one * 1e3:8.2f} ms (every sample of every signal kept)")
    print(f"one run, simulate()      : {whole * 1e3:8.2f} ms (engine + derived metrics + result)")
    print(f"one run, NumPy reference : {ref * 1e3:8.1f} ms")
    print(f"ratio reference/compiled : {ref / one:8.0f} x")

    simulate(sc, controller=args.controller, runs=8, save=MetricsOnly())
    batch = best_of(
        lambda: simulate(sc, controller=args.controller, runs=args.runs, save=MetricsOnly()), 3
    )
    steps = args.runs * sc.n_steps
    print(
        f"{args.runs}-run batch      : {batch:8.2f} s total, {batch / args.runs * 1e3:.2f} ms/run, "
        f"{steps / batch:.3g} run-steps/s"
    )

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "stratoship", "simulate", "--out", tmp]
        subprocess.run(cmd, check=True, capture_output=True)  # warm the cache
        cold = best_of(lambda: subprocess.run(cmd, check=True, capture_output=True), 3)
    print(f"`stratoship simulate` cold process, warm cache: {cold:.2f} s")
    print(
        "targets: one run <= 10 ms; 1,000-run batch <= 5 s; cold simulate <= 5 s -> "
        f"{'ok' if one <= 0.010 else 'MISSED'} / "
        f"{'ok' if batch <= 5.0 else 'MISSED'} / {'ok' if cold <= 5.0 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
