"""The outputs that a refactor must keep bit for bit: hashes of what the CLI writes.

``python tests/golden.py tests/data/golden_2db8554.json`` writes the hashes of the files
that ``stratoship simulate`` and ``stratoship campaign`` write for every preset and law (and
a variant scenario with wind, substeps, actuator limits, boundary layers and a target
dispersion); ``tests/test_golden.py`` recomputes them and compares. The stored file was
written by the code of commit 2db8554, the last commit before the engine became open
(issue 9), so the test shows that every existing scenario keeps its results.

Outputs gained columns and keys since (:data:`ADDED`: the wind's channels and metrics,
issue 10). The hashes are of each file's canonical form without them (the other columns'
text, byte for byte; JSON re-serialised with sorted keys), so a result that was there keeps
its bits and a new one does not count. Runs in a wind change on purpose (added mass on the
air-relative acceleration): their hashes are those of the code that made that change
(:data:`WIND_CHANGED`; docs/wind.md gives the size of the change).

**The CPU.** numpy dispatches its array ``power`` (and ``cbrt``) by the CPU: a build with
AVX-512 uses numpy's own routines, others the C library's, and the last bits differ. The
hashes first stored came from a machine of the first kind; on an AMD EPYC with AVX2, the
code of 2db8554 itself wrote other bits in the files that hold NTSMC's and FLS-FTSMC's
finite-time predictions (runs.csv, metrics.json, the campaign's runs), and only there.
Those predictions are now computed with the C library's ``pow`` per value (the engine's own
powers already were), whatever numpy does, and the stored hashes are those the code of
2db8554 (and, for the wind's runs, of the wind's commit 48a58ad) writes on a machine where
numpy's power is the C library's: the bits the code gives now on any CPU.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

PRESETS = ("yang2019", "yang2019-plausible")
LAWS = ("smc", "ntsmc", "fls-ftsmc", "none")

#: A variant of yang2019 that exercises wind, substeps, limits, boundary layers, dispersion.
VARIANT = """
name = "golden-variant"
[plant]
preset = "plausible"
[initial]
eta = [150.0, 50.0, 0.001]
nu = [8.0, 3.0, 0.0]
[target]
eta = [1800.0, 950.0, 0.86]
[simulation]
duration = 60.0
substeps = 3
[controller.smc]
boundary_layer = [0.5, 0.5, 0.01]
[controller.ntsmc]
p = 7
q = 5
[controller.fls-ftsmc]
boundary_layer = 0.1
[actuators]
tau_max = [2.0e5, 2.0e5, 5.0e6]
[wind]
velocity = [3.0, -2.0]
[uncertainty.target]
distribution = "uniform"
eta = [50.0, 50.0, 0.1]
"""

#: A short campaign scenario (the campaign's table is the thing to keep).
CAMPAIGN = """
name = "golden-campaign"
[initial]
eta = [150.0, 50.0, 0.001]
nu = [8.0, 3.0, 0.0]
[target]
eta = [1800.0, 950.0, 0.86]
[simulation]
duration = 40.0
"""


#: Columns and keys added after 2db8554, by decision (issue 10: the wind; issue 11: station
#: keeping).
ADDED: frozenset[str] = frozenset(
    {"wind_x", "wind_y", "airspeed", "turb_u", "turb_v",
     "wind_mean", "wind_max", "turbulence_sigma", "peak_airspeed",
     "within_1km", "within_5km", "p95_excursion", "max_excursion"}
)  # fmt: skip
#: Outputs of a run in a wind (the variant's constant 3, -2 m/s): changed by the wind fix.
WIND_CHANGED: tuple[str, ...] = ("simulate/variant/",)


def _canonical(path: Path) -> bytes:
    """The file's bytes without the :data:`ADDED` columns (CSV) or keys (JSON)."""
    if path.suffix == ".json":
        data = json.loads(path.read_text(encoding="utf-8"))
        return json.dumps(_without(data), sort_keys=True).encode()
    if path.suffix == ".csv":
        lines = path.read_text(encoding="utf-8").splitlines()
        header = lines[0].split(",")
        keep = [i for i, name in enumerate(header) if name not in ADDED]
        if len(keep) == len(header):
            return path.read_bytes()
        out = [",".join(row[i] for i in keep) for row in (line.split(",") for line in lines)]
        return ("\n".join(out) + "\n").encode()
    return path.read_bytes()


def _without(data: object) -> object:
    if isinstance(data, dict):
        return {k: _without(v) for k, v in data.items() if k not in ADDED}
    if isinstance(data, list):
        return [_without(v) for v in data]
    return data


def _sha(path: Path) -> str:
    return hashlib.sha256(_canonical(path)).hexdigest()


def _simulate(main: object, args: list[str]) -> None:
    code = main(args)  # type: ignore[operator]
    if code != 0:
        raise RuntimeError(f"stratoship {' '.join(args)} exited {code}")


def outputs(work: Path) -> dict[str, str]:
    """Run the CLI into ``work`` and hash what it writes."""
    import pandas as pd

    from stratoship.cli import main

    hashes: dict[str, str] = {}
    variant = work / "variant.toml"
    variant.write_text(VARIANT, encoding="utf-8")
    for scenario in (*PRESETS, str(variant)):
        label = Path(scenario).stem
        for law in LAWS:
            out = work / f"{label}-{law}"
            _simulate(main, ["simulate", "--scenario", scenario, "--controller", law,
                             "--runs", "20", "--seed", "3", "--out", str(out)])  # fmt: skip
            for name in ("trajectory.csv", "metrics.json", "runs.csv"):
                hashes[f"simulate/{label}/{law}/{name}"] = _sha(out / name)
    campaign = work / "campaign.toml"
    campaign.write_text(CAMPAIGN, encoding="utf-8")
    out = work / "campaign"
    _simulate(main, ["campaign", "--scenario", str(campaign), "--runs", "40", "--seed", "5",
                     "--out", str(out), "--quiet"])  # fmt: skip
    table = pd.read_parquet(out / "runs").sort_values(["controller", "run"], kind="stable")
    table = table.drop(columns=[c for c in table.columns if c in ADDED])
    text = table.to_csv(index=False, float_format="%.17g")
    hashes["campaign/runs"] = hashlib.sha256(text.encode()).hexdigest()
    hashes["campaign/summary.csv"] = _sha(out / "summary.csv")
    return hashes


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        result = outputs(Path(tmp))
    Path(sys.argv[1]).write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"{len(result)} hashes -> {sys.argv[1]}")
