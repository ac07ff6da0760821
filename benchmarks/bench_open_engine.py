"""The open engine against the closed one it replaced (commit 2db8554), in one run.

Run: ``python benchmarks/bench_open_engine.py`` (from the repository, its venv active).

It builds commit 2db8554 from git into a temporary virtual environment (``git archive``,
``pip install --no-deps``, which fetches the build backend from the package index; the
environment sees this one's packages through a ``.pth`` line, so both codes run on the same
numpy and numba), then measures, alternating the two codes so that the machine's drift hits
both alike:

* one 300 s yang2019 FLS-FTSMC run, every sample kept (best of many);
* a 1,000-run yang2019 FLS-FTSMC batch, metrics only, all cores (best of a few);
* the first use: ``stratoship simulate --runs 100`` in a fresh process with an empty
  kernel cache (compile included), then the same command warm (best of three); both codes
  with their bytecode (:func:`first_use`).

and, on the open engine only:

* the example plugin law (examples/plugins/speed_limited_pd.py) against the built-in SMC,
  per run-step in a batch (the contract asks for at most 1.5 times);
* the Stepper's cost per call.

Ratios are open / closed: below 1 the open engine is faster. The targets (issue 9): one run
and the batch within 1.10 times; first use <= 30 s; warm start <= 2 s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASE = "2db8554"
ROOT = Path(__file__).resolve().parent.parent

#: What each environment measures (the same source runs on both codes: their public API).
WORKER = r"""
import json, sys, time
import numpy as np
from stratoship import MetricsOnly, scenario_preset, simulate
from stratoship.engine import Trajectories, run_batch
from stratoship.params import AirshipParams
from stratoship.simulate import draw_plants

what, reps = sys.argv[1], int(sys.argv[2])
sc = scenario_preset("yang2019")
law = sc.law("fls-ftsmc")
plant = AirshipParams.from_array(draw_plants(sc, runs=1, seed=0)[0])
simulate(sc, controller="fls-ftsmc", runs=20, save=MetricsOnly())  # compile or load


def one():
    run_batch(plant=[plant], nominal=sc.params, controller=law, aero=sc.aero,
              disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d,
              rho=sc.rho, duration=sc.duration, dt=sc.dt, substeps=sc.substeps,
              wind=sc.wind, limits=sc.limits, tolerances=sc.tolerances, save=Trajectories())


def batch():
    simulate(sc, controller="fls-ftsmc", runs=1000, save=MetricsOnly())


fn = one if what == "one" else batch
one()
times = []
for _ in range(reps):
    t0 = time.perf_counter()
    fn()
    times.append(time.perf_counter() - t0)
print(json.dumps({"best": min(times), "median": sorted(times)[len(times) // 2]}))
"""


def _run(cmd: list[str], env: dict[str, str], timeout: float = 1800.0) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed:\n{done.stderr[-3000:]}")
    return done.stdout


def build_base(folder: Path) -> Path:
    """Commit 2db8554 installed into a temporary venv; returns its python."""
    src = folder / "src"
    src.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", BASE], capture_output=True,
                             check=True).stdout  # fmt: skip
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    venv = folder / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True)  # fmt: skip
    here = subprocess.run([sys.executable, "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True)  # fmt: skip
    # this environment's packages (numpy, numba, ...), not its editable stratoship: a path
    # line in a .pth adds the folder; the .pth files inside it are not processed
    Path(site.stdout.strip(), "_shared_packages.pth").write_text(here.stdout.strip() + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    site.stdout.strip(), str(src)], check=True, capture_output=True)  # fmt: skip
    code = "import stratoship; print(stratoship.__file__)"
    check = subprocess.run([str(python), "-c", code], capture_output=True, text=True)
    if check.returncode != 0:
        raise RuntimeError(f"the baseline venv cannot import stratoship:\n{check.stderr[-3000:]}")
    if str(ROOT) in check.stdout:
        raise RuntimeError(f"the baseline venv imports this checkout: {check.stdout}")
    return python


def measure(python: Path, env: dict[str, str], what: str, reps: int) -> float:
    out = _run([str(python), "-c", WORKER, what, str(reps)], env)
    return float(json.loads(out.strip().splitlines()[-1])["best"])


def first_use(python: Path, stratoship: list[str], tmp: Path, label: str) -> tuple[float, float]:
    """Wall time of ``simulate --runs 100`` with an empty kernel cache, then warm (the best
    of three).

    Both codes run as an installed package runs, with their bytecode: the baseline's pip
    install wrote it, and this checkout's first run writes its ``__pycache__`` (ignored by
    git), whatever ``PYTHONDONTWRITEBYTECODE`` says (set, every import of the checkout's
    modules compiles their source again: 0.3-0.4 s of a warm start on 2 cores).
    """
    cache = tmp / f"cache-{label}"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "STRATOSHIP_CACHE_DIR": str(cache / "k")}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    cmd = [str(python), *stratoship, "simulate", "--runs", "100", "--out", str(tmp / f"o-{label}")]
    t0 = time.perf_counter()
    _run(cmd, env)
    cold = time.perf_counter() - t0
    warm = []
    for _ in range(3):  # the best of three, as for every other measure here
        t0 = time.perf_counter()
        _run(cmd, env)
        warm.append(time.perf_counter() - t0)
    return cold, min(warm)


def open_engine_only() -> dict[str, float]:
    """Plugin vs SMC per run-step, and the Stepper's cost per call (this code only)."""
    import numpy as np

    import stratoship as ss
    from stratoship.simulate import draw

    (plugin,) = ss.load_plugin(ROOT / "examples" / "plugins" / "speed_limited_pd.py")
    sc = ss.scenario_preset("yang2019")
    d = draw(sc, seed=0, stop=512)
    kw = {"nominal": sc.params, "aero": sc.aero, "disturbance": sc.disturbance,
          "eta0": sc.eta0, "nu0": sc.nu0, "eta_d": sc.eta_d, "rho": sc.rho,
          "duration": sc.duration, "dt": sc.dt, "save": ss.MetricsOnly()}  # fmt: skip
    out: dict[str, float] = {}
    for name in ("smc", plugin):
        law = sc.law(name)
        ss.run_batch(plant=d.params[:32], controller=law, **kw)
        best = min(
            _timed(lambda law=law: ss.run_batch(plant=d.params, controller=law, **kw))
            for _ in range(3)
        )
        out[name] = best / (512 * sc.n_steps) * 1e9
    stepper = ss.Stepper(sc, controller="fls-ftsmc")
    eta, nu = np.array(sc.eta0), np.array(sc.nu0)
    stepper.command(0.0, eta, nu)
    n = 20000
    t0 = time.perf_counter()
    for k in range(1, n):
        stepper.command(k * sc.dt, eta, nu)
    out["stepper_us"] = (time.perf_counter() - t0) / (n - 1) * 1e6
    return out


def _timed(fn: object) -> float:
    t0 = time.perf_counter()
    fn()  # type: ignore[operator]
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=3, help="alternations of the two codes")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        print(f"building {BASE} into a temporary venv ...", flush=True)
        base_python = build_base(tmp / "base")
        here = Path(sys.executable)
        envs = {}
        for label in ("closed", "open"):
            cache = tmp / f"bench-cache-{label}"
            envs[label] = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
                           "STRATOSHIP_CACHE_DIR": str(cache / "k")}  # fmt: skip
        pythons = {"closed": base_python, "open": here}
        print("first use (empty cache) and warm start of `stratoship simulate --runs 100` ...",
              flush=True)  # fmt: skip
        starts = {label: first_use(pythons[label], ["-m", "stratoship"], tmp, label)
                  for label in ("closed", "open")}  # fmt: skip
        results: dict[str, dict[str, list[float]]] = {
            label: {"one": [], "batch": []} for label in pythons
        }
        for r in range(args.rounds):
            for label in ("closed", "open") if r % 2 == 0 else ("open", "closed"):
                results[label]["one"].append(measure(pythons[label], envs[label], "one", 25))
                results[label]["batch"].append(measure(pythons[label], envs[label], "batch", 3))
            print(f"  round {r + 1}/{args.rounds} done", flush=True)
    extra = open_engine_only()
    one = {k: min(v["one"]) for k, v in results.items()}
    batch = {k: min(v["batch"]) for k, v in results.items()}
    cores = os.cpu_count()
    print(f"\nyang2019 FLS-FTSMC, 30,000 steps of 0.01 s, {cores} cores; best of each code")
    print(f"{'':34s}{'2db8554':>12s}{'open':>12s}{'open/2db8554':>14s}")
    print(f"{'one 300 s run, every sample kept':34s}{one['closed'] * 1e3:10.2f}ms"
          f"{one['open'] * 1e3:10.2f}ms{one['open'] / one['closed']:14.3f}")  # fmt: skip
    print(f"{'1,000-run batch, metrics only':34s}{batch['closed']:11.3f}s"
          f"{batch['open']:11.3f}s{batch['open'] / batch['closed']:14.3f}")  # fmt: skip
    for label in ("closed", "open"):
        cold, warm = starts[label]
        name = "2db8554" if label == "closed" else "open"
        print(f"first use, simulate --runs 100 ({name}): {cold:6.1f} s cold, {warm:5.2f} s warm")
    ratio = extra["speed-limited-pd"] / extra["smc"]
    print(
        f"plugin law per run-step in a 512-run batch: {extra['speed-limited-pd']:.1f} ns, "
        f"built-in SMC {extra['smc']:.1f} ns: {ratio:.2f}x (target <= 1.5)"
    )
    print(f"Stepper, FLS-FTSMC: {extra['stepper_us']:.1f} us per call (target <= 20)")
    cold, warm = starts["open"]
    verdicts = [
        ("one run within 1.10x", one["open"] / one["closed"] <= 1.10),
        ("batch within 1.10x", batch["open"] / batch["closed"] <= 1.10),
        ("first use <= 30 s", cold <= 30.0),
        ("warm start <= 2 s", warm <= 2.0),
        ("plugin <= 1.5x SMC", ratio <= 1.5),
        ("Stepper <= 20 us", extra["stepper_us"] <= 20.0),
    ]
    print("targets: " + "; ".join(f"{n} {'ok' if ok else 'MISSED'}" for n, ok in verdicts))


if __name__ == "__main__":
    main()
