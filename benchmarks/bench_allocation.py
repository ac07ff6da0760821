"""The compiled allocation alone, on the demands a law makes, started cold and warm.

Run: ``python benchmarks/bench_allocation.py [--minutes M] [--laws pid,ntsmc]`` (from the
repository, its venv active).

For each law, ``--minutes`` of ``station-calm`` (haps20 and its three propellers, run 0)
are flown once and the law's demand and the propellers' angles logged at every sample.
Then :func:`stratoship.actuators.kernels.allocate_lane` is timed over those demands, as
the engine calls it at each sample:

* **static**: the allocation of the swivels (the layout's pack, kept elimination and
  factor: ``fixed``);
* **held**: the thrusts at the logged angles (the angle pack, its ``B`` rewritten per call).

each once with a warm start (the lane's last optimum and working set, as the engine runs
it) and once without (every active set from ``phi = 0``), best of three, in one process.
The printed ratio is cold / warm; the check is the largest difference of the delivered
force between the two, per unit of the allocation's scale (rounding: below 1e-7).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import numpy.typing as npt
from numba import njit

from stratoship import scenario_preset, simulate
from stratoship.actuators.allocation import (
    AllocationPack,
    AllocationWorkspace,
    allocation_pack,
    allocation_workspace,
    angle_pack,
)
from stratoship.actuators.haps20 import haps20_layout
from stratoship.actuators.kernels import allocate_lane

FloatArray = npt.NDArray[np.float64]
CHANNELS = ("tau_cmd_u", "tau_cmd_v", "tau_cmd_r", "angle_left", "angle_right", "angle_stern")


@njit(cache=False)
def _drive(
    pack: AllocationPack, ws: AllocationWorkspace, D: FloatArray, prop: FloatArray,
    held: bool, warm: FloatArray, out: FloatArray,
) -> int:  # pragma: no cover  # fmt: skip
    """Allocate every row of ``D`` (demand, then the angles), in order, as one lane; the
    delivered force into ``out``; returns the calls saturated."""
    n = pack.B.shape[1]
    n_prop = prop.shape[1]
    f = np.zeros(n)
    thrust = np.zeros(n_prop)
    angle = np.zeros(n_prop)
    delta = np.zeros(0)
    tau = np.zeros(3)
    alpha = np.zeros(n_prop)
    saturated = 0
    for k in range(D.shape[0]):
        for i in range(n_prop):
            alpha[i] = D[k, 3 + i]
            if held:  # the angle pack at the logged angles (actuator_lanes' rewrite)
                j = pack.act_var[i]
                c = math.cos(alpha[i])
                s = math.sin(alpha[i])
                pack.B[0, j] = c
                pack.B[1, j] = s
                pack.B[2, j] = prop[0, i] * s - prop[1, i] * c
                pack.act_centre[i] = alpha[i]
        status = allocate_lane(pack, ws, 0.0, D[k, 0], D[k, 1], D[k, 2], alpha, f, thrust,
                               angle, delta, tau, not held, warm, 0)  # fmt: skip
        saturated += status != 0
        for r in range(3):
            out[k, r] = tau[r]
    return saturated


def _demands(law: str, minutes: float) -> FloatArray:
    """The law's demand and the propellers' angles at every sample of run 0."""
    sc = scenario_preset("station-calm").with_changes(duration=60.0 * minutes, output_every=0.0)
    result = simulate(sc, controller=law, runs=1)
    channels = list(result.channels)
    rows = result.trajectories[0]
    return np.ascontiguousarray(np.stack([rows[:, channels.index(c)] for c in CHANNELS], 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0, help="demands logged per law")
    parser.add_argument("--laws", default="pid,super-twisting,ntsmc", help="comma-separated")
    args = parser.parse_args()
    if not args.minutes > 0.0:
        parser.error(f"--minutes must be > 0, got {args.minutes}")
    layout = haps20_layout()
    pack = allocation_pack(layout)
    prop = np.array([[p.x for p in layout.propellers], [p.y for p in layout.propellers]])
    print(f"allocate_lane on {args.minutes:g} min of station-calm demands (best of 3):")
    for law in (s.strip() for s in args.laws.split(",") if s.strip()):
        D = _demands(law, args.minutes)
        for held in (False, True):
            base = angle_pack(pack) if held else pack
            times = {"cold": math.inf, "warm": math.inf}
            outs = {}
            for _ in range(3):  # alternated, so that the machine's drift hits both alike
                for name in ("cold", "warm"):
                    rows = 1 + 2 * base.B.shape[1] if name == "warm" else 0
                    p = base._replace(B=base.B.copy(), act_centre=base.act_centre.copy())
                    warm = np.zeros((rows, 1))
                    warm[:1] = -1.0
                    out = np.zeros((D.shape[0], 3))
                    t0 = time.perf_counter()
                    saturated = _drive(p, allocation_workspace(p), D, prop, held, warm, out)
                    seconds = (time.perf_counter() - t0) / D.shape[0] * 1e6
                    times[name] = min(times[name], seconds)
                    outs[name] = out
            diff = float(np.max(np.abs(outs["cold"] - outs["warm"]) / pack.tau_scale))
            print(f"  {law:15s} {'held' if held else 'static':6s} saturated "
                  f"{saturated / D.shape[0]:6.1%}: cold {times['cold']:6.3f} us/call, warm "
                  f"{times['warm']:6.3f} us/call, cold / warm {times['cold'] / times['warm']:4.2f}"
                  f"; largest difference {diff:.1e}")  # fmt: skip


if __name__ == "__main__":
    main()
