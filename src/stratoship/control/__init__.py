"""Control laws of Yang (2019), Section 3, and the controller contract."""

from __future__ import annotations

from stratoship.control.base import Controller, ControllerPack, NoControl
from stratoship.control.fls_ftsmc import FLSFTSMC
from stratoship.control.fuzzy import FuzzyApproximator
from stratoship.control.ntsmc import NTSMC, finite_time
from stratoship.control.smc import SMC

__all__ = [
    "CONTROLLERS",
    "FLSFTSMC",
    "NTSMC",
    "SMC",
    "Controller",
    "ControllerPack",
    "FuzzyApproximator",
    "NoControl",
    "finite_time",
]

#: The laws by their command-line name.
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls for cls in (SMC, NTSMC, FLSFTSMC, NoControl)
}
