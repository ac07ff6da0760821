"""Every law flies the paper's manoeuvre on the physical airship, within its limits (issue 11).

``yang2019-physical``: haps20 (9.2 t, three 1 kN swivelling propellers, +-15 %) from
(150 m, 50 m, 0.001 rad) to (1800 m, 950 m, 0.86 rad) through a reference model, each law
with its haps20 gains (``src/stratoship/actuators/haps20_gains.toml``, tuned by the
procedure of docs/station-keeping.md). Flown here on airships the tuning never saw.
"""

from __future__ import annotations

import numpy as np
import pytest

from stratoship.control.registry import BUILTIN_LAWS
from stratoship.engine import MetricsOnly, Status
from stratoship.scenario import haps20_laws, scenario_preset
from stratoship.simulate import simulate

#: Fresh airships: the tuning used seeds 0-3 and validated on its own streams.
SEED = 11
RUNS = 6
#: The laws with haps20 gains (every built-in law but "none", which commands nothing).
LAWS = [name for name in BUILTIN_LAWS if name != "none"]
#: Arrived: final position error (m) and yaw error (rad) below these.
ARRIVED = (1.0, 0.01)


def test_the_gains_file_covers_every_built_in_law_for_each_mission() -> None:
    for mission, preset in (("manoeuvre", "yang2019-physical"), ("station", "station-windy")):
        laws = haps20_laws(mission)
        assert sorted(laws) == sorted(LAWS)
        sc = scenario_preset(preset)
        for name, law in laws.items():
            assert sc.law(name) == law
            # and they are this airship's, not the paper's defaults
            assert law != type(law)(), name
    with pytest.raises(ValueError, match="mission must be one of"):
        haps20_laws("loiter")


@pytest.mark.parametrize("law", LAWS)
def test_every_law_arrives_on_yang2019_physical_within_limits(law: str) -> None:
    sc = scenario_preset("yang2019-physical")
    out = simulate(sc, controller=law, runs=RUNS, seed=SEED, save=MetricsOnly())
    m = out.metrics
    assert all(Status(int(s)) == Status.OK for s in out.status), law
    final = np.hypot(m["final_e_x"], m["final_e_y"])
    position, yaw = ARRIVED
    assert np.all(final < position), (law, final)  # m
    assert np.all(np.abs(m["final_e_psi"]) < yaw), (law, m["final_e_psi"])  # rad
    assert np.all(m["peak_airspeed"] <= 25.0), (law, m["peak_airspeed"])  # m/s
    # thrust within limits (the allocation and the states hold them; 1 is the limit)
    assert np.all(m["peak_thrust_fraction"] <= 1.0 + 1e-12), (law, m["peak_thrust_fraction"])
    # and it followed the reference model all the way (the excursion from eta_d(t))
    assert np.all(m["max_excursion"] < 50.0), (law, m["max_excursion"])
