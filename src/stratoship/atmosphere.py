"""U.S. Standard Atmosphere 1976, 0 to 86 km geometric altitude.

The lower atmosphere of the 1976 standard is defined by seven layers of linear
molecular-scale temperature in *geopotential* altitude, from 0 to 84.852 km'
(which is 86 km geometric). This module takes *geometric* altitude, converts
it to geopotential altitude with ``H = r0 z / (r0 + z)`` and evaluates the
layer formulas with the molar mass held at its sea-level value ``M0``.

The temperature returned is the molecular-scale temperature ``T_M`` of [1]_. It
equals the kinetic temperature up to 80 km; between 80 and 86 km the standard's
kinetic temperature is lower by the molar-mass ratio ``M / M0`` (at most 0.042 %,
186.87 K against ``T_M`` = 186.946 K at 86 km). Pressure, density and speed of
sound are those of the standard throughout, since they depend on ``T_M`` only.

The layer base temperatures and pressures are not tabulated here: they are
computed once, at import, by the layer recursion starting from the sea-level
values ``T0 = 288.15 K`` and ``P0 = 101325 Pa``.

References
----------
.. [1] NOAA, NASA and USAF, "U.S. Standard Atmosphere, 1976", NOAA-S/T 76-1562,
   U.S. Government Printing Office, Washington, D.C., October 1976.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["AtmosphereState", "density", "us1976", "us1976_density"]

# --- Constants of NOAA-S/T 76-1562 (Table 2 and section 1.2) -----------------------------
_R_STAR = 8.31432
"""Universal gas constant used by the standard, J/(mol K)."""
_M0 = 28.9644e-3
"""Sea-level mean molar mass of air, kg/mol."""
_R_AIR = _R_STAR / _M0
"""Specific gas constant of air, J/(kg K) (about 287.05287)."""
_G0 = 9.80665
"""Standard gravitational acceleration, m/s^2."""
_R0 = 6356766.0
"""Effective Earth radius for the geopotential conversion, m."""
_GAMMA = 1.4
"""Ratio of specific heats of air."""
_T0 = 288.15
"""Sea-level temperature, K."""
_P0 = 101325.0
"""Sea-level pressure, Pa."""

_MIN_ALTITUDE = 0.0
"""Lowest supported geometric altitude, m."""
_MAX_ALTITUDE = 86000.0
"""Highest supported geometric altitude, m."""

# Layer bases in geopotential metres and the molecular-scale temperature gradients in K/m'.
# The last base (84852 m') is the top of the seventh layer; it is only used as a layer
# boundary, since 86 km geometric lies 0.05 m' above it and is evaluated in layer 7.
_LAYER_BASES: tuple[float, ...] = (
    0.0,
    11000.0,
    20000.0,
    32000.0,
    47000.0,
    51000.0,
    71000.0,
    84852.0,
)
_LAPSE_RATES: tuple[float, ...] = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)
_N_LAYERS = len(_LAPSE_RATES)


def _layer_temperature(base_temperature: float, lapse_rate: float, dh: float) -> float:
    """Temperature ``dh`` geopotential metres above a layer base, K."""
    return base_temperature + lapse_rate * dh


def _layer_pressure(
    base_temperature: float, base_pressure: float, lapse_rate: float, dh: float
) -> float:
    """Pressure ``dh`` geopotential metres above a layer base (eqs. 33a, 33b of [1]), Pa."""
    if lapse_rate == 0.0:
        return base_pressure * math.exp(-_G0 * dh / (_R_AIR * base_temperature))
    temperature = _layer_temperature(base_temperature, lapse_rate, dh)
    return base_pressure * math.pow(base_temperature / temperature, _G0 / (_R_AIR * lapse_rate))


def _build_layer_bases() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Run the layer recursion from sea level.

    Returns
    -------
    temperatures : tuple of float
        Base temperature of each of the seven layers, K.
    pressures : tuple of float
        Base pressure of each of the seven layers, Pa.
    """
    temperatures = [_T0]
    pressures = [_P0]
    for i in range(_N_LAYERS - 1):
        dh = _LAYER_BASES[i + 1] - _LAYER_BASES[i]
        temperatures.append(_layer_temperature(temperatures[i], _LAPSE_RATES[i], dh))
        pressures.append(_layer_pressure(temperatures[i], pressures[i], _LAPSE_RATES[i], dh))
    return tuple(temperatures), tuple(pressures)


_BASE_TEMPERATURES, _BASE_PRESSURES = _build_layer_bases()

# Array copies for the vectorised path.
_BASES_ARR = np.asarray(_LAYER_BASES[:_N_LAYERS], dtype=np.float64)
_LAPSE_ARR = np.asarray(_LAPSE_RATES, dtype=np.float64)
_BASE_T_ARR = np.asarray(_BASE_TEMPERATURES, dtype=np.float64)
_BASE_P_ARR = np.asarray(_BASE_PRESSURES, dtype=np.float64)


def _range_error(value: float) -> ValueError:
    return ValueError(
        f"altitude must be in [{_MIN_ALTITUDE:.0f}, {_MAX_ALTITUDE:.0f}] m, got {value!r}"
    )


def _check_altitude(altitude: float) -> float:
    """Return ``altitude`` as a float, or raise ``ValueError`` if it is not supported."""
    z = float(altitude)
    if not (math.isfinite(z) and _MIN_ALTITUDE <= z <= _MAX_ALTITUDE):
        raise _range_error(z)
    return z


def _geopotential(z: float) -> float:
    """Geopotential altitude (m') of geometric altitude ``z`` (m), eq. 18 of [1]."""
    return _R0 * z / (_R0 + z)


@dataclass(frozen=True, slots=True)
class AtmosphereState:
    """Thermodynamic state of the U.S. Standard Atmosphere 1976 at one altitude.

    Attributes
    ----------
    altitude : float
        Geometric altitude, m.
    temperature : float
        Molecular-scale temperature ``T_M``, K (the kinetic temperature below 80 km).
    pressure : float
        Static pressure, Pa.
    density : float
        Mass density, kg/m^3.
    speed_of_sound : float
        Speed of sound ``sqrt(gamma R T)`` with ``gamma = 1.4``, m/s.
    """

    altitude: float
    temperature: float
    pressure: float
    density: float
    speed_of_sound: float


def us1976(altitude: float) -> AtmosphereState:
    """Evaluate the U.S. Standard Atmosphere 1976 at one geometric altitude.

    Parameters
    ----------
    altitude : float
        Geometric altitude above mean sea level, m, in ``[0, 86000]``.

    Returns
    -------
    AtmosphereState
        Temperature (K), pressure (Pa), density (kg/m^3) and speed of sound (m/s)
        at ``altitude``.

    Raises
    ------
    ValueError
        If ``altitude`` is not finite or lies outside ``[0, 86000]`` m.

    References
    ----------
    .. [1] NOAA, NASA and USAF, "U.S. Standard Atmosphere, 1976", NOAA-S/T 76-1562,
       Washington, D.C., October 1976.

    Examples
    --------
    >>> state = us1976(0.0)
    >>> round(state.density, 4), round(state.speed_of_sound, 2)
    (1.225, 340.29)
    """
    z = _check_altitude(altitude)
    h = _geopotential(z)
    layer = min(max(bisect_right(_LAYER_BASES, h) - 1, 0), _N_LAYERS - 1)
    dh = h - _LAYER_BASES[layer]
    base_t = _BASE_TEMPERATURES[layer]
    lapse = _LAPSE_RATES[layer]
    temperature = _layer_temperature(base_t, lapse, dh)
    pressure = _layer_pressure(base_t, _BASE_PRESSURES[layer], lapse, dh)
    return AtmosphereState(
        altitude=z,
        temperature=temperature,
        pressure=pressure,
        density=pressure / (_R_AIR * temperature),
        speed_of_sound=math.sqrt(_GAMMA * _R_AIR * temperature),
    )


def density(altitude: float) -> float:
    """Air density of the U.S. Standard Atmosphere 1976.

    Parameters
    ----------
    altitude : float
        Geometric altitude above mean sea level, m, in ``[0, 86000]``.

    Returns
    -------
    float
        Mass density, kg/m^3.

    Raises
    ------
    ValueError
        If ``altitude`` is not finite or lies outside ``[0, 86000]`` m.

    See Also
    --------
    us1976 : The full atmospheric state.
    us1976_density : The vectorised form.

    References
    ----------
    .. [1] NOAA, NASA and USAF, "U.S. Standard Atmosphere, 1976", NOAA-S/T 76-1562,
       Washington, D.C., October 1976.
    """
    return us1976(altitude).density


def us1976_density(altitude: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Vectorised air density of the U.S. Standard Atmosphere 1976.

    Parameters
    ----------
    altitude : array_like
        Geometric altitudes above mean sea level, m, each in ``[0, 86000]``.

    Returns
    -------
    numpy.ndarray
        Mass density, kg/m^3, as ``float64`` with the shape of ``altitude`` (0-d for a
        scalar input). Agrees with :func:`density` element by element to rounding.

    Raises
    ------
    ValueError
        If any element is not finite or lies outside ``[0, 86000]`` m; the message names
        the first offending value.

    References
    ----------
    .. [1] NOAA, NASA and USAF, "U.S. Standard Atmosphere, 1976", NOAA-S/T 76-1562,
       Washington, D.C., October 1976.
    """
    z = np.asarray(altitude, dtype=np.float64)
    bad = ~(np.isfinite(z) & (z >= _MIN_ALTITUDE) & (z <= _MAX_ALTITUDE))
    if np.any(bad):
        raise _range_error(float(z[bad].flat[0]))
    h = _R0 * z / (_R0 + z)
    layer = np.clip(np.searchsorted(_BASES_ARR, h, side="right") - 1, 0, _N_LAYERS - 1)
    dh = h - _BASES_ARR[layer]
    base_t = _BASE_T_ARR[layer]
    lapse = _LAPSE_ARR[layer]
    temperature = base_t + lapse * dh
    isothermal = lapse == 0.0
    safe_lapse = np.where(isothermal, 1.0, lapse)
    gradient_ratio = (base_t / temperature) ** (_G0 / (_R_AIR * safe_lapse))
    isothermal_ratio = np.exp(-_G0 * dh / (_R_AIR * base_t))
    pressure = _BASE_P_ARR[layer] * np.where(isothermal, isothermal_ratio, gradient_ratio)
    # np.asarray keeps a 0-d input a 0-d array (arithmetic alone would give a numpy scalar).
    result: npt.NDArray[np.float64] = np.asarray(pressure / (_R_AIR * temperature))
    return result
