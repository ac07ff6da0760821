"""An embeddable controller step: the engine's controller, one sample at a time.

:class:`Stepper` runs a scenario's control law, compiled, outside the simulation: give it
the measured state at each controller sample and it returns the body force the engine
would command - for a hardware-in-the-loop rig, a ROS node or your own simulator::

    stepper = stratoship.Stepper(scenario, controller="fls-ftsmc")
    stepper.reset()
    for k in range(n):
        tau = stepper.command(k * dt, eta, nu)    # numpy array (3,): N, N, N m

It is the engine's own controller phase (:func:`stratoship.engine.kernel.stepper_command`):
the same errors, law, feed-forward, force mapping and actuator limits, and the law's state
(adaptive weights, integrators, the previous ``e_dot``) carried from call to call. Fed the
states a simulation logged, it gives the logged force of every sample, to the rounding of
``cos psi`` and ``sin psi``: the engine carries them from step to step, the stepper
computes them from ``psi``.

With a weathervaning watch circle (``[reference] heading = "wind"``) the heading it holds
comes from the wind: pass the wind measured at the airship to each
:meth:`Stepper.command` (``wind=``), and the stepper filters it as the engine does.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import numpy.typing as npt

from stratoship.control.base import ControlLaw, LawContext
from stratoship.engine.codegen import announce_compile, core_function, law_functions, law_stepper
from stratoship.engine.layout import N_CORE
from stratoship.engine.wind_lanes import vane_step
from stratoship.guidance import VANE_MIN_WIND, vane_gain
from stratoship.scenario import Scenario

__all__ = ["Stepper"]

FloatArray = npt.NDArray[np.float64]


class Stepper:
    """A scenario's control law as a function of the measured state, sample by sample.

    Parameters
    ----------
    scenario : Scenario
        Its nominal airship is the controller's model; its target or moving reference,
        sample time ``dt``, aerodynamics, air density and actuator limits are used.
    controller : str or ControlLaw, optional
        A law name (its gains from the scenario) or a law object; default the scenario's.

    Notes
    -----
    :meth:`command` is meant to be called once per controller sample, ``t = k dt``, in
    order (the law's state steps once per call, and laws such as FLS-FTSMC difference
    ``e_dot`` over one sample). :meth:`reset` starts over.
    """

    def __init__(self, scenario: Scenario, controller: str | ControlLaw | None = None) -> None:
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        law = controller if isinstance(controller, ControlLaw) else scenario.law(controller)
        self.scenario = scenario
        self.law = law
        self.dt = float(scenario.dt)
        self._reference = scenario.reference
        self._origin = np.array(scenario.eta_d, dtype=np.float64)
        self._tracking = bool(scenario.reference.tracking)
        self._vane = vane_gain(scenario.reference, self.dt)  # 0: the target's heading
        # a reference model is an integral from t = 0: tabulated once over the horizon, at
        # the engine's sample times (the same table as a batch's), and read by row
        self._table: FloatArray | None = None
        if self._tracking and scenario.reference.needs_start:
            n_steps = round(scenario.duration / self.dt)
            self._table = scenario.reference.table(
                np.arange(n_steps + 1, dtype=np.float64) * self.dt, self._origin,
                eta0=scenario.eta0, nu0=scenario.nu0,
            )  # fmt: skip
        ctx = LawContext(
            nominal=scenario.params, aero=scenario.aero, rho=float(scenario.rho), dt=self.dt,
            eta_d=scenario.eta_d, tracking=self._tracking,
        )  # fmt: skip
        self._V, self._T, self._rows = law.pack(ctx).arrays()
        self._init = law_functions(law, 1)[0]
        self._law_step = law_stepper(law)
        aero = scenario.aero.pack()
        self._model = (
            scenario.params.to_array(), float(scenario.rho), int(aero.kind),
            np.ascontiguousarray(aero.coefficients, dtype=np.float64),
            np.ascontiguousarray(aero.table, dtype=np.float64),
            np.array(scenario.limits.tau_max, dtype=np.float64),
        )  # fmt: skip
        self._mapping = int(law.mapping_code())
        self._width = N_CORE + sum(size for _, size in type(law).blocks)
        self._x = np.zeros(8)
        self._ref = np.zeros((1, 9))
        self._tau = np.zeros(3)
        self.reset()

    def reset(self) -> None:
        """Start over: the law's state at t = 0 (the scenario's initial state and target)."""
        self._W = np.zeros(self._width)
        self._S = tuple(np.zeros((rows, 1)) for rows in self._rows)
        x0 = np.array([*self.scenario.eta0, *self.scenario.nu0], dtype=np.float64)
        eta_d = np.zeros(3) if self._tracking else self._origin.copy()
        ref0 = self._reference_at(0.0)[0:3].copy() if self._tracking else eta_d.copy()
        args = ((0,), x0, self.scenario.params.to_array(), eta_d, ref0, self._init, self._V,
                self._T, self._W, self._S)  # fmt: skip
        core_function("stepper_init", 1, args)(*args)
        self.k = 0
        self._step = None

    def _reference_at(self, t: float) -> FloatArray:
        """The reference's row ``eta_d, eta_d_dot, eta_d_ddot`` at ``t``, shape (9,)."""
        row: object
        if self._table is not None:
            k = round(t / self.dt)
            if 0 <= k < self._table.shape[0] and math.isclose(k * self.dt, t, abs_tol=1e-9):
                row = self._table[k]
            else:
                sc = self.scenario
                row = self._reference.table([t], self._origin, eta0=sc.eta0, nu0=sc.nu0)[0]
        else:
            row = self._reference.table([t], self._origin)[0]
        return np.asarray(row, dtype=np.float64)

    def command(
        self,
        t: float,
        eta: npt.ArrayLike,
        nu: npt.ArrayLike,
        *,
        heading: npt.ArrayLike | None = None,
        wind: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """The body force at this sample.

        Parameters
        ----------
        t : float
            Time of the sample, s (``k dt`` for the ``k``-th call since :meth:`reset`; the
            moving reference is evaluated at ``t``).
        eta : array_like, shape (3,)
            Measured pose ``[x, y, psi]`` (m, m, rad).
        nu : array_like, shape (3,)
            Measured body velocity ``[u, v, r]`` (m/s, m/s, rad/s).
        heading : array_like, shape (2,), optional
            ``(cos psi, sin psi)`` as the engine carries them (an environment's
            ``info["heading"]``, :meth:`stratoship.engine.Batch.states`): the force is then
            the engine's own, bit for bit. Default: computed from ``psi``.
        wind : array_like, shape (2,), optional
            The earth-frame wind measured at the airship at this sample, m/s (what a
            simulation logs as ``wind_x``, ``wind_y``). Required with a weathervaning watch
            circle, whose next heading it sets; read by no other reference.

        Returns
        -------
        numpy.ndarray, shape (3,)
            ``tau = [tau_u, tau_v, tau_r]`` (N, N, N m), clipped to the actuator limits.

        Raises
        ------
        ValueError
            If a value is not finite or has the wrong shape, or ``wind`` is missing under a
            weathervaning watch circle.
        """
        x = self._x
        try:
            x[0:3] = np.asarray(eta, dtype=np.float64).reshape(3)
            x[3:6] = np.asarray(nu, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise ValueError(f"eta and nu must be 3 numbers each, got {eta!r} and {nu!r}") from None
        carried = heading is not None
        if carried:
            try:
                x[6:8] = np.asarray(heading, dtype=np.float64).reshape(2)
            except (TypeError, ValueError):
                raise ValueError(
                    f"heading must be 2 numbers (cos psi, sin psi), got {heading!r}"
                ) from None
        else:
            x[6:8] = 0.0
        t = float(t)
        if not (math.isfinite(t) and np.all(np.isfinite(x))):
            raise ValueError(
                f"t, eta, nu and heading must be finite, got {t!r}, {eta!r}, {nu!r}, {heading!r}"
            )
        w_x = w_y = 0.0
        if self._vane > 0.0:
            if wind is None:
                raise ValueError(
                    "wind (the measured (w_x, w_y), m/s) is required: the scenario's watch "
                    "circle weathervanes (reference.heading = 'wind')"
                )
            try:
                w_x, w_y = (float(v) for v in np.asarray(wind, dtype=np.float64).reshape(2))
            except (TypeError, ValueError):
                raise ValueError(f"wind must be 2 numbers (w_x, w_y), got {wind!r}") from None
            if not (math.isfinite(w_x) and math.isfinite(w_y)):
                raise ValueError(f"wind must be finite, got {wind!r}")
        if self._tracking:
            self._ref[0] = self._reference_at(t)
        args = (self.k, t, x, carried, self._ref, *self._model, self._tracking, self.dt,
                self._mapping, self._V, self._T, self._W, self._S, self._tau)  # fmt: skip
        step = self._step
        if step is None:  # compile (or load) once; then call the compiled entry point
            fn = self._law_step
            with announce_compile(
                sys.modules[fn.__module__], "stepper", f"the {self.law.name!r} stepper"
            ):
                fn(*args)
            step = self._step = fn.overloads[fn.signatures[0]].entry_point
        else:
            step(*args)
        if self._vane > 0.0:  # the heading of the next sample, from this sample's wind
            vane_step(self._W, self.k, w_x, w_y, self._vane, VANE_MIN_WIND)
        self.k += 1
        return self._tau.copy()
