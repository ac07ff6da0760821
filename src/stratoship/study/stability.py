"""How fast a hull held nose into a steady wind turns away from it: the yaw divergence.

A slender hull is directionally unstable: at a sideslip ``beta`` the Munk moment of the
added masses, ``(m_v - m_u) u_r v_r`` (the ``C_A(nu_r) nu_r`` term of (2)), turns it further
from the airflow, and the aerodynamic restoring moment of the fins (``C_n`` of (8)) undoes
only part of it. Holding station in a wind of speed ``V`` means flying at the airspeed
``V`` with the ground speed zero, and the question for the yaw loop is how fast that
equilibrium runs away when nobody steers.

:func:`yaw_divergence` linearises the open-loop model (1)-(2) (:func:`stratoship.reference.
plant_rhs`, the project's NumPy reference, with its wind terms) about that equilibrium: the
airship at rest over the ground, heading 0, in the uniform wind ``(-V, 0)`` that meets it
nose on, the force ``tau`` held at the trim that balances the drag. Its states ``psi, u, v,
r`` (the position does not enter the dynamics of a uniform wind) are perturbed by central
differences. The largest real part of the eigenvalues is the divergence rate ``lambda``
(1/s): a heading error of a few tenths of a degree doubles every ``ln 2 / lambda`` s, and a
yaw loop must turn the yaw moment round faster than that. With the model's quadratic
aerodynamics every force at the equilibrium scales with ``V^2`` and the rate with ``V``.

docs/station-keeping.md compares it, for ``haps20``, with how fast the propellers can turn
their yaw moment round (the thrust-rate limit and the swivel's slew rate of
docs/actuators.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from stratoship.control.base import number
from stratoship.disturbances import Disturbance
from stratoship.model.aero import AeroModel
from stratoship.params import AirshipParams
from stratoship.reference import n_term, plant_rhs

__all__ = ["YawStability", "yaw_divergence"]

FloatArray = npt.NDArray[np.float64]

#: The perturbed states: indices into ``[x, y, psi, u, v, r]``.
_STATES = (2, 3, 4, 5)


@dataclass(frozen=True, slots=True)
class YawStability:
    """The linearised open-loop dynamics of a hull held nose into a steady wind.

    Attributes
    ----------
    airspeed : float
        The wind's speed, which is the airspeed on station, m/s.
    jacobian : numpy.ndarray, shape (4, 4)
        ``d [psi_dot, u_dot, v_dot, r_dot] / d [psi, u, v, r]`` at the equilibrium
        (1/s, and the units the states give).
    eigenvalues : numpy.ndarray, shape (4,), complex
        Its eigenvalues, 1/s, ordered by descending real part.
    rate : float
        The largest real part, 1/s: > 0 is a divergence.
    """

    airspeed: float
    jacobian: FloatArray
    eigenvalues: npt.NDArray[np.complex128]
    rate: float

    @property
    def e_folding(self) -> float:
        """``1 / rate``, s: the time a small heading error takes to grow e-fold (``inf``
        where the equilibrium does not diverge)."""
        return 1.0 / self.rate if self.rate > 0.0 else math.inf

    @property
    def doubling(self) -> float:
        """``ln 2 / rate``, s (``inf`` where the equilibrium does not diverge)."""
        return math.log(2.0) / self.rate if self.rate > 0.0 else math.inf


def yaw_divergence(
    params: AirshipParams, aero: AeroModel, rho: float, airspeed: float
) -> YawStability:
    """The divergence of a hull held on station nose into a steady wind of ``airspeed``.

    Parameters
    ----------
    params : AirshipParams
        The airship.
    aero : AeroModel
        Its aerodynamic coefficients (8).
    rho : float
        Air density, kg/m^3 (> 0).
    airspeed : float
        The wind's speed, m/s (> 0): the airship is at rest over the ground, heading 0, in
        the wind ``(-airspeed, 0)``, which meets it nose on (``nu_r = [airspeed, 0, 0]``).

    Returns
    -------
    YawStability

    Raises
    ------
    ValueError
        ``rho`` or ``airspeed`` not a finite number > 0 (the message names it).
    """
    if not isinstance(params, AirshipParams):
        raise TypeError(f"params must be an AirshipParams, got {type(params).__name__}")
    if not isinstance(aero, AeroModel):
        raise TypeError(f"aero must be an AeroModel, got {type(aero).__name__}")
    rho = number("rho", rho, low=0.0)
    V = number("airspeed", airspeed, low=0.0)
    wind = (-V, 0.0)
    x0 = np.zeros(6)
    # the trim: tau balances N(nu) at nu = 0, nu_r = [V, 0, 0] (the drag), so x0 is at rest
    tau = n_term(params, aero, rho, np.zeros(3), np.array([V, 0.0, 0.0]))
    disturbance = Disturbance()  # none

    def rhs(x: FloatArray) -> FloatArray:
        return plant_rhs(0.0, x, tau, params, aero, rho, disturbance, wind)[list(_STATES)]

    jac = np.empty((len(_STATES), len(_STATES)))
    for col, i in enumerate(_STATES):
        # a step of about 1e-6 of the state's scale (rad, or m/s at the airspeed's scale)
        h = 1e-6 if i == 2 or i == 5 else 1e-6 * V
        up = x0.copy()
        down = x0.copy()
        up[i] += h
        down[i] -= h
        jac[:, col] = (rhs(up) - rhs(down)) / (2.0 * h)
    eig = np.asarray(np.linalg.eigvals(jac), dtype=np.complex128)
    eig = eig[np.argsort(-eig.real, kind="stable")]
    return YawStability(airspeed=V, jacobian=jac, eigenvalues=eig, rate=float(eig[0].real))
