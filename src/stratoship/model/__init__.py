"""The 3-DOF horizontal airship model of Yang (2019), Section 2."""

from __future__ import annotations

from stratoship.model.aero import AeroModel, DefaultAero, NoAero, TabulatedAero, aero_model
from stratoship.model.airship import mass_matrix_inverse

__all__ = [
    "AeroModel",
    "DefaultAero",
    "NoAero",
    "TabulatedAero",
    "aero_model",
    "mass_matrix_inverse",
]
