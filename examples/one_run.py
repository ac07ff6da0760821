"""One run of the paper's FLS-FTSMC on a perturbed airship: metrics and the Fig. 5 panels.

Run: ``python examples/one_run.py [--controller smc] [--duration 300] [--out out/example]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import stratoship as ss
from stratoship.plots import plot_run, save_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--controller", default="fls-ftsmc", choices=sorted(ss.CONTROLLERS))
    parser.add_argument("--duration", type=float, default=300.0, help="horizon, s")
    parser.add_argument("--out", type=Path, default=Path("out/example"))
    args = parser.parse_args()

    scenario = ss.scenario_preset("yang2019").with_changes(duration=args.duration)
    run = ss.simulate(scenario, controller=args.controller, seed=0)[0]
    m = run.metrics
    print(f"{args.controller} on {scenario.name}: {run.status.name.lower()}")
    print(f"  settling time          {m['settling_time']:.2f} s")
    print(f"  final position error   {m['final_position_error']:.3g} m")
    print(f"  peak speed             {m['peak_speed']:.1f} m/s")
    print(f"  chattering of tau_u    {m['chatter_tau_u']:.3g} N/s")
    df = run.to_dataframe()  # t, x, y, psi, u, v, r, tau_*, a_*, s_*, V, f_hat_*, f_*, e_*
    print(f"  trajectory: {len(df)} rows x {len(df.columns)} columns")
    path = save_figure(plot_run(run), args.out / f"{args.controller}.png")
    print(f"  figure: {path}")


if __name__ == "__main__":
    main()
