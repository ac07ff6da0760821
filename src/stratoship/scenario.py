"""Scenarios: a frozen description of one study, named presets, and a TOML round trip.

A :class:`Scenario` says which airship (parameter preset, overrides, uncertainty, altitude,
aerodynamics), which manoeuvre (initial state, target, horizon, step), which disturbance,
actuator limits and metric tolerances, and the gains of every control law; ``controller``
names the law run by default. ``Scenario.to_toml()`` writes it and ``Scenario.from_toml``
reads it back unchanged. Files are validated at the boundary by pydantic models that
forbid unknown keys; every error names the field and the value.

Presets
-------
``yang2019``
    The paper's Section 4 as written: Table 1 as printed, +-15 % uniform uncertainty on
    every parameter, the lateral disturbance ``0.2 cos(pi t / 100) N``, eta0, nu0, eta_d,
    300 s, the paper's gains, and the project's choices where the paper gives none
    (docs/reproduction.md).
``yang2019-plausible``
    The same with the physically plausible yaw inertia (``plant.preset = "plausible"``).
``yang2019-wind``
    The paper's manoeuvre in a 10 m/s mean wind (along x) with Dryden turbulence of
    sigma = 1.5 m/s (MIL-F-8785C fig. 7 gives 0 for "light" and "moderate" at 20 km; 1.5 m/s
    is its 1e-4 exceedance level there, 1.46 m/s, rounded; docs/wind.md).
``stratosphere-ble``
    Holding station at the origin for 24 h in an ERA5-trained wind field at 5,500 Pa (about
    20 km; a field per run, the optional ``ble`` extra), the paper's airship and laws,
    dt = 0.1 s, one row of trajectory.csv per 10 s.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from stratoship.actuators.layout import ActuatorLayout
from stratoship.atmosphere import density
from stratoship.bounds import non_finite_problem, scenario_size_problem
from stratoship.control.base import ControlLaw
from stratoship.control.registry import (
    BUILTIN_LAWS,
    PluginError,
    law_class,
    law_names,
    load_plugin,
)
from stratoship.disturbances import Disturbance, DisturbanceTerm, yang2019_disturbance
from stratoship.engine.config import Limits, Tolerances
from stratoship.guidance import (
    FixedTarget,
    Reference,
    ReferenceModel,
    WatchCircle,
    reference_from_dict,
)
from stratoship.model.aero import AeroModel, DefaultAero, NoAero, TabulatedAero
from stratoship.params import PARAM_NAMES, AirshipParams, preset
from stratoship.uncertainty import Dispersion, ParameterDistribution, UncertaintyModel
from stratoship.wind import FieldSpec, Gust, MeanWind, Tide, Turbulence, Wind, WindSeries
from stratoship.wind.parts import DAY
from stratoship.wind.turbulence import SCALE_LENGTH

__all__ = ["PRESET_NAMES", "Scenario", "ScenarioError", "scenario_preset"]


class ScenarioError(ValueError):
    """A scenario file or value is invalid; the message names the field and the value."""


# ----------------------------------------------------------------- file schema (pydantic)

Num = Annotated[float, Strict()]
Int = Annotated[int, Strict()]
Vec3 = Annotated[list[Num], Field(min_length=3, max_length=3)]
Vec2 = Annotated[list[Num], Field(min_length=2, max_length=2)]
Gain = Num | Vec3


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Plant(_Section):
    preset: str = "table1"
    uncertainty: Num = 0.15
    altitude: Num = 20000.0
    m: Num | None = None
    m_u: Num | None = None
    m_v: Num | None = None
    I_z: Num | None = None
    I_r: Num | None = None
    x_G: Num | None = None
    y_G: Num | None = None
    z_G: Num | None = None
    K: Num | None = None


class _Aero(_Section):
    model: Literal["default", "none", "table"] = "default"
    C_D0: Num = 0.035
    C_Y_fin: Num = -0.12
    C_Y_cross: Num = -0.8
    C_n_fin: Num = 0.13
    C_X: list[Num] | None = None  # model = "table": values on a uniform beta grid
    C_Y: list[Num] | None = None
    C_n: list[Num] | None = None


class _Pose(_Section):
    eta: Vec3


class _Initial(_Section):
    eta: Vec3
    nu: Vec3


class _Simulation(_Section):
    duration: Num = 300.0
    dt: Num = 0.01
    substeps: Int = 1
    max_speed: Num = 1000.0
    max_yaw_rate: Num = 10.0


class _Controller(_Section):
    """``[controller]``: ``name`` (the law run by default) and one table per law, each
    validated by its law (:meth:`stratoship.control.base.ControlLaw.from_dict`)."""

    model_config = ConfigDict(extra="allow", frozen=True)
    name: str = "fls-ftsmc"


class _Term(_Section):
    axis: Literal["u", "v", "r"]
    amplitude: Num
    omega: Num = 0.0
    phase: Num = 0.0


class _Disturbance(_Section):
    scale: Num = 1.0
    terms: list[_Term] = Field(default_factory=list)


class _Actuators(_Section):
    """``[actuators]``: the ``tau_max`` clip of the law's force and, optionally, a layout
    of propellers and fins (read by :meth:`stratoship.actuators.ActuatorLayout.from_dict`)."""

    tau_max: Vec3 = Field(default_factory=lambda: [math.inf] * 3)
    name: str | None = None
    propeller: list[Any] | None = None
    fin: list[Any] | None = None


class _Metrics(_Section):
    position_tol: Num = 1.0
    yaw_tol: Num = 0.01


class _Tide(_Section):
    preset: str | None = None
    amplitude: Vec2 | None = None
    period: Num | None = None
    phase: Num | None = None


class _Gust(_Section):
    start: Num
    duration: Num
    amplitude: Vec2


class _Turbulence(_Section):
    model: Literal["dryden"] = "dryden"
    intensity: str | None = None
    sigma: Num | None = None
    scale_length: Num = SCALE_LENGTH
    min_airspeed: Num = 1.0
    sample_dt: Num = 0.1


class _Output(_Section):
    every: Num = 0.0


class _Field(_Section):
    source: Literal["ble"] = "ble"
    pressure: Num = 5500.0


class _Wind(_Section):
    velocity: Vec2 = Field(default_factory=lambda: [0.0, 0.0])
    field: _Field | None = None
    series: str | None = None
    tides: list[_Tide] = Field(default_factory=list)
    gusts: list[_Gust] = Field(default_factory=list)
    turbulence: _Turbulence | None = None


class _ParameterDistribution(_Section):
    distribution: Literal["uniform", "normal", "fixed"]
    fraction: Num | None = None


class _InitialDispersion(_Section):
    distribution: Literal["none", "uniform", "normal"] = "none"
    eta: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    nu: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])


class _TargetDispersion(_Section):
    distribution: Literal["none", "uniform", "normal"] = "none"
    eta: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])


class _Uncertainty(_Section):
    parameters: dict[str, _ParameterDistribution] = Field(default_factory=dict)
    initial: _InitialDispersion = Field(default_factory=_InitialDispersion)
    target: _TargetDispersion = Field(default_factory=_TargetDispersion)


class _ScenarioFile(_Section):
    name: str
    description: str = ""
    plugins: list[str] = Field(default_factory=list)
    plant: _Plant = Field(default_factory=_Plant)
    aerodynamics: _Aero = Field(default_factory=_Aero)
    initial: _Initial
    target: _Pose
    simulation: _Simulation = Field(default_factory=_Simulation)
    controller: _Controller = Field(default_factory=_Controller)
    disturbance: _Disturbance = Field(default_factory=_Disturbance)
    actuators: _Actuators = Field(default_factory=_Actuators)
    metrics: _Metrics = Field(default_factory=_Metrics)
    output: _Output = Field(default_factory=_Output)
    wind: _Wind = Field(default_factory=_Wind)
    uncertainty: _Uncertainty = Field(default_factory=_Uncertainty)
    reference: dict[str, Any] = Field(default_factory=dict)


def keep_every(seconds: float, dt: float, *, where: str) -> int:
    """Samples between kept rows for an interval of ``seconds`` (0: every sample).

    Raises
    ------
    ValueError
        Unless ``seconds`` is 0 or a finite whole number (>= 1) of ``dt``; the message names
        ``where``.
    """
    if not math.isfinite(seconds) or seconds < 0.0:
        raise ValueError(f"{where} must be finite and >= 0 s, got {seconds!r}")
    if seconds == 0.0:
        return 1
    k = round(seconds / dt)
    if k < 1 or not math.isclose(k * dt, seconds, rel_tol=1e-9):
        raise ValueError(f"{where} must be a whole number of steps dt={dt!r} s, got {seconds!r}")
    return int(k)


def _wind(w: _Wind, altitude: float, base: Path | None) -> Wind:
    """The ``[wind]`` section as a :class:`Wind` (each part validated where it is built)."""
    try:
        parts: list[MeanWind | WindSeries | Tide | Gust] = []
        mean = MeanWind((w.velocity[0], w.velocity[1]), where="wind")
        if not mean.is_zero:
            parts.append(mean)
        if w.series is not None:
            path = Path(w.series)
            path = path if path.is_absolute() or base is None else base / path
            parts.append(WindSeries.from_file(path, where="wind.series"))
        for i, tide in enumerate(w.tides):
            where = f"wind.tides[{i}]"
            if tide.preset is not None:
                if tide.period is not None:
                    raise ValueError(f"{where}.period is set by its preset {tide.preset!r}")
                amplitude = None if tide.amplitude is None else (tide.amplitude[0],
                                                                 tide.amplitude[1])  # fmt: skip
                parts.append(Tide.preset(tide.preset, amplitude, tide.phase, where=where))
            else:
                if tide.amplitude is None:
                    raise ValueError(f"{where} needs an amplitude = [a_x, a_y] or a preset")
                parts.append(
                    Tide((tide.amplitude[0], tide.amplitude[1]),
                         DAY if tide.period is None else tide.period,
                         0.0 if tide.phase is None else tide.phase, where=where)
                )  # fmt: skip
        for i, g in enumerate(w.gusts):
            parts.append(Gust(g.start, g.duration, (g.amplitude[0], g.amplitude[1]),
                              where=f"wind.gusts[{i}]"))  # fmt: skip
        turbulence = None
        if (t := w.turbulence) is not None:
            if (t.intensity is None) == (t.sigma is None):
                raise ValueError(
                    "wind.turbulence needs exactly one of intensity (light, moderate, severe) "
                    f"or sigma (m/s), got intensity={t.intensity!r}, sigma={t.sigma!r}"
                )
            extra = {"scale_length": t.scale_length, "min_airspeed": t.min_airspeed,
                     "sample_dt": t.sample_dt}  # fmt: skip
            turbulence = (
                Turbulence.from_intensity(t.intensity, altitude, **extra)
                if t.intensity is not None
                else Turbulence(sigma=t.sigma, **extra)  # type: ignore[arg-type]
            )
        wind_field = None
        if w.field is not None:
            wind_field = FieldSpec(w.field.source, w.field.pressure)
            wind_field.require()
        return Wind(tuple(parts), turbulence, wind_field)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def wind_to_dict(wind: Wind) -> dict[str, Any]:
    """The ``[wind]`` section of a :class:`Wind` (what :func:`_wind` reads back)."""
    out: dict[str, Any] = {"velocity": list(wind.mean)}
    series = [p for p in wind.parts if isinstance(p, WindSeries)]
    if len(series) > 1:
        raise ScenarioError("a scenario file holds one wind.series; this wind has several")
    if series:
        if not series[0].source:
            raise ScenarioError("wind.series given inline has no file to write to a scenario")
        out["series"] = series[0].source
    tides = [p for p in wind.parts if isinstance(p, Tide)]
    if tides:
        out["tides"] = [
            {"amplitude": list(t.amplitude), "period": t.period, "phase": t.phase} for t in tides
        ]
    gusts = [p for p in wind.parts if isinstance(p, Gust)]
    if gusts:
        out["gusts"] = [
            {"start": g.start, "duration": g.duration, "amplitude": list(g.amplitude)}
            for g in gusts
        ]
    if wind.field is not None:
        out["field"] = {"source": wind.field.source, "pressure": wind.field.pressure}
    if (t := wind.turbulence) is not None:
        out["turbulence"] = {
            "model": "dryden", "sigma": t.sigma, "scale_length": t.scale_length,
            "min_airspeed": t.min_airspeed, "sample_dt": t.sample_dt,
        }  # fmt: skip
    return out


def _is_key(part: object) -> bool:
    """A location part that is a key or index, not a pydantic union-branch tag."""
    return isinstance(part, int) or (
        isinstance(part, str) and "[" not in part and part not in {"float", "int", "str"}
    )


def _validation_message(err: ValidationError) -> str:
    errors = err.errors()
    first = errors[0]
    parts = [p for p in first["loc"] if _is_key(p)]
    loc = ".".join(str(part) for part in parts).replace("fls_ftsmc", "fls-ftsmc")
    if first["type"] == "extra_forbidden":
        return f"unknown key {loc!r} (value {first.get('input')!r})"
    if first["type"] == "missing":
        return f"missing key {loc!r}"
    same_field = [e for e in errors if [p for p in e["loc"] if _is_key(p)] == parts]
    if len(same_field) > 1:
        # a union (a gain is a number or 3 numbers): report the field, not the branches
        return f"{loc} must be a number or a list of 3 numbers, got {first.get('input')!r}"
    return f"{loc}: {first['msg']}, got {first.get('input')!r}"


# ----------------------------------------------------------------- the scenario


@dataclass(frozen=True)
class Scenario:
    """A frozen, validated description of a simulation study.

    Parameters
    ----------
    name : str
        Scenario name (a preset name or a file's ``name``).
    eta0 : tuple of 3 floats
        Initial pose [x (m), y (m), psi (rad)].
    nu0 : tuple of 3 floats
        Initial body velocity [u (m/s), v (m/s), r (rad/s)].
    eta_d : tuple of 3 floats
        Target pose.
    description : str
    plant_preset : {"table1", "plausible"}
        Parameter preset of :mod:`stratoship.params`.
    overrides : tuple of (str, float)
        Parameters replacing the preset's values.
    uncertainty : float
        Half-width of the uniform relative error on every parameter that
        ``uncertainty_model`` does not list, in [0, 1).
    altitude : float
        Geometric altitude, m (sets the air density, US 1976).
    aero : AeroModel
    duration, dt : float
        Horizon and controller/plant step, s.
    substeps : int
        RK4 steps per controller sample.
    limits : Limits
    tolerances : Tolerances
    controller : str
        Law run by default: a name of :func:`stratoship.control.law_names`.
    laws : dict of str to ControlLaw
        The gains of the built-in laws, of the laws of ``plugins`` and of any law given
        (the defaults of those not given); :meth:`law` gives any other registered law its
        defaults.
    disturbance : Disturbance
    wind : Wind
        The wind (:mod:`stratoship.wind`); a pair ``(w_x, w_y)`` (m/s) is a constant one.
    uncertainty_model : UncertaintyModel
        Per-parameter distributions and dispersions of the initial state and target
        (the file's ``[uncertainty]`` section; default: none beyond ``uncertainty``).
    reference : Reference
        What the airship follows (the ``[reference]`` section; default the target, held).
    plugins : tuple of str
        Plugin files whose laws the scenario may use (absolute paths; a file's
        ``plugins`` are relative to the file).
    output_every : float
        The interval between the rows ``simulate`` keeps, s (``[output] every``; 0: every
        controller sample); a whole number of ``dt``. The metrics see every step anyway.
    actuators : ActuatorLayout, optional
        The propellers and fins that make the force (the ``[[actuators.propeller]]`` and
        ``[[actuators.fin]]`` tables; docs/actuators.md). Default none: the law's force,
        clipped to ``limits.tau_max``, acts on the airship directly. With a layout the
        clipped force is the demand the allocation shares among the actuators.
    """

    name: str
    eta0: tuple[float, float, float]
    nu0: tuple[float, float, float]
    eta_d: tuple[float, float, float]
    description: str = ""
    plant_preset: str = "table1"
    overrides: tuple[tuple[str, float], ...] = ()
    uncertainty: float = 0.15
    altitude: float = 20000.0
    aero: AeroModel = field(default_factory=DefaultAero)
    duration: float = 300.0
    dt: float = 0.01
    substeps: int = 1
    limits: Limits = field(default_factory=Limits)
    tolerances: Tolerances = field(default_factory=Tolerances)
    controller: str = "fls-ftsmc"
    laws: dict[str, ControlLaw] = field(default_factory=dict)
    disturbance: Disturbance = field(default_factory=Disturbance)
    wind: Wind = field(default_factory=Wind)
    uncertainty_model: UncertaintyModel = field(default_factory=UncertaintyModel)
    reference: Reference = field(default_factory=FixedTarget)
    plugins: tuple[str, ...] = ()
    output_every: float = 0.0
    actuators: ActuatorLayout | None = None

    def __post_init__(self) -> None:
        plugins = tuple(str(p) for p in self.plugins)
        object.__setattr__(self, "plugins", plugins)
        own: list[str] = []  # the laws of the scenario's own plugin files
        for path in plugins:
            try:
                own += load_plugin(path)
            except PluginError as exc:
                raise ScenarioError(str(exc)) from None
        if not isinstance(self.wind, Wind):
            try:
                values = [float(v) for v in self.wind]
                if len(values) != 2:
                    raise ValueError(f"wind.velocity must be 2 values, got {values}")
                object.__setattr__(self, "wind", Wind.constant(values))
            except (TypeError, ValueError) as exc:
                raise ScenarioError(str(exc)) from None
        try:
            self.wind.check_horizon(self.duration)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        for fname in ("eta0", "nu0", "eta_d"):
            values = getattr(self, fname)
            label = {"eta0": "initial.eta", "nu0": "initial.nu", "eta_d": "target.eta"}[fname]
            if len(values) != 3:
                raise ScenarioError(f"{label} must have 3 values, got {list(values)}")
            if not all(math.isfinite(float(v)) for v in values):
                raise ScenarioError(f"{label} must be finite, got {list(values)}")
            object.__setattr__(self, fname, tuple(float(v) for v in values))
        if not (0.0 <= self.uncertainty < 1.0):
            raise ScenarioError(f"plant.uncertainty must be in [0, 1), got {self.uncertainty!r}")
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ScenarioError(f"simulation.dt must be finite and > 0, got {self.dt!r}")
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ScenarioError(
                f"simulation.duration must be finite and > 0, got {self.duration!r}"
            )
        if (size_problem := scenario_size_problem(self)) is not None:
            raise ScenarioError(size_problem)
        n_steps = round(self.duration / self.dt)
        if n_steps < 1 or not math.isclose(n_steps * self.dt, self.duration, rel_tol=1e-9):
            raise ScenarioError(
                f"simulation.duration must be a whole number of steps of dt={self.dt!r}, "
                f"got {self.duration!r}"
            )
        if self.substeps < 1:
            raise ScenarioError(f"simulation.substeps must be >= 1, got {self.substeps!r}")
        try:
            object.__setattr__(self, "output_every", float(self.output_every))
            keep_every(self.output_every, self.dt, where="output.every")
        except (TypeError, ValueError) as exc:
            raise ScenarioError(str(exc)) from None
        names = law_names()
        if self.controller not in names:
            raise ScenarioError(f"controller.name must be one of {names}, got {self.controller!r}")
        if not isinstance(self.reference, Reference):
            raise ScenarioError(f"reference must be a Reference, got {self.reference!r}")
        try:
            self.reference.check_horizon(self.duration)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        if self.actuators is not None and not isinstance(self.actuators, ActuatorLayout):
            raise ScenarioError(f"actuators must be an ActuatorLayout, got {self.actuators!r}")
        unknown = [name for name, _ in self.overrides if name not in PARAM_NAMES]
        if unknown:
            raise ScenarioError(
                f"plant.{unknown[0]} is not a parameter; parameters are {list(PARAM_NAMES)}"
            )
        overrides = dict(self.overrides)
        object.__setattr__(
            self,
            "overrides",
            tuple((name, float(overrides[name])) for name in PARAM_NAMES if name in overrides),
        )
        unknown_laws = [name for name in self.laws if name not in names]
        if unknown_laws:
            raise ScenarioError(f"controller.{unknown_laws[0]} is not a law; laws are {names}")
        # the gains of the built-in laws, of its own plugins' and of those it was given; a
        # law another plugin registered in this process is not the scenario's (its file
        # would name a section that a process without that plugin cannot read)
        scope = dict.fromkeys([*BUILTIN_LAWS, *own, *self.laws])
        laws = {name: self.laws.get(name) or law_class(name)() for name in scope}
        object.__setattr__(self, "laws", laws)
        try:
            self.params  # noqa: B018  (validates preset and overrides)
            self.rho  # noqa: B018
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None

    # -- derived values

    @property
    def watch_radius(self) -> float | None:
        """The watch circle's radius ``R`` (m) of a ``watch-circle`` reference, else None."""
        return self.reference.radius if isinstance(self.reference, WatchCircle) else None

    @property
    def params(self) -> AirshipParams:
        """The nominal airship: the preset with the overrides applied."""
        base = preset(self.plant_preset)
        if not self.overrides:
            return base
        try:
            return base.replace(**dict(self.overrides))
        except ValueError as exc:
            raise ScenarioError(str(exc).replace("AirshipParams.", "plant.")) from None

    @property
    def rho(self) -> float:
        """Air density at the scenario altitude, kg/m^3 (US 1976)."""
        try:
            return density(self.altitude)
        except ValueError as exc:
            raise ScenarioError(f"plant.altitude: {exc}") from None

    @property
    def keep_every(self) -> int:
        """Controller samples between the rows ``simulate`` keeps (``output_every / dt``)."""
        return keep_every(self.output_every, self.dt, where="output.every")

    @property
    def n_steps(self) -> int:
        """Number of plant steps (controller samples minus one)."""
        return round(self.duration / self.dt)

    def law(self, name: str | None = None) -> ControlLaw:
        """The control law ``name`` (default: the scenario's) with the scenario's gains.

        A law registered after the scenario was built (a plugin loaded later) gets its
        defaults.
        """
        key = self.controller if name is None else name
        if key in self.laws:
            return self.laws[key]
        if key in law_names():
            return law_class(key)()
        raise ScenarioError(f"controller must be one of {law_names()}, got {key!r}")

    def with_changes(self, **changes: Any) -> Scenario:
        """A validated copy with some fields replaced."""
        return replace(self, **changes)

    # -- TOML

    def to_dict(self) -> dict[str, Any]:
        """The scenario as the nested dictionary of its TOML file."""
        plant: dict[str, Any] = {
            "preset": self.plant_preset,
            "uncertainty": self.uncertainty,
            "altitude": self.altitude,
        }
        plant.update(dict(self.overrides))
        aero: dict[str, Any] = {"model": self.aero.name}
        if isinstance(self.aero, DefaultAero):
            aero.update(C_D0=self.aero.C_D0, C_Y_fin=self.aero.C_Y_fin,
                        C_Y_cross=self.aero.C_Y_cross, C_n_fin=self.aero.C_n_fin)  # fmt: skip
        elif isinstance(self.aero, TabulatedAero):
            aero.update(C_X=list(self.aero.C_X), C_Y=list(self.aero.C_Y),
                        C_n=list(self.aero.C_n))  # fmt: skip
        controller: dict[str, Any] = {"name": self.controller}
        for name, law in self.laws.items():
            section = law.to_dict()
            if section:
                controller[name] = section
        return {
            "name": self.name,
            "description": self.description,
            **({"plugins": list(self.plugins)} if self.plugins else {}),
            "plant": plant,
            "aerodynamics": aero,
            "initial": {"eta": list(self.eta0), "nu": list(self.nu0)},
            "target": {"eta": list(self.eta_d)},
            "simulation": {
                "duration": self.duration,
                "dt": self.dt,
                "substeps": self.substeps,
                "max_speed": self.limits.max_speed,
                "max_yaw_rate": self.limits.max_yaw_rate,
            },
            "controller": controller,
            "disturbance": {
                "scale": self.disturbance.scale,
                "terms": [
                    {"axis": t.axis, "amplitude": t.amplitude, "omega": t.omega, "phase": t.phase}
                    for t in self.disturbance.terms
                ],
            },
            "actuators": {
                "tau_max": list(self.limits.tau_max),
                **({} if self.actuators is None else self.actuators.to_dict()),
            },
            "metrics": {"position_tol": self.tolerances.position, "yaw_tol": self.tolerances.yaw},
            **({"output": {"every": self.output_every}} if self.output_every else {}),
            "wind": wind_to_dict(self.wind),
            **({} if self.uncertainty_model.is_default else
               {"uncertainty": _uncertainty_dict(self.uncertainty_model)}),
            **({} if isinstance(self.reference, FixedTarget)
               else {"reference": self.reference.to_dict()}),
        }  # fmt: skip

    def to_toml(self) -> str:
        """The scenario as TOML text that :meth:`from_toml` reads back unchanged."""
        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, base: str | Path | None = None) -> Scenario:
        """Build and validate a scenario from the nested dictionary of a TOML file.

        ``plugins`` paths are relative to ``base`` (a folder; default the working folder).

        Raises
        ------
        ScenarioError
            Naming the field and the value.
        """
        try:
            f = _ScenarioFile.model_validate(data)
        except ValidationError as exc:
            raise ScenarioError(_validation_message(exc)) from None
        if (finite_problem := non_finite_problem(data)) is not None:
            raise ScenarioError(finite_problem)
        try:
            return cls._from_file_model(f, None if base is None else Path(base))
        except ScenarioError:
            raise
        except (ValueError, TypeError) as exc:
            raise ScenarioError(str(exc)) from None

    @classmethod
    def _from_file_model(cls, f: _ScenarioFile, base: Path | None) -> Scenario:
        overrides = tuple(
            (name, float(value))
            for name in PARAM_NAMES
            if (value := getattr(f.plant, name)) is not None
        )
        aero: AeroModel
        a = f.aerodynamics
        table = {"C_X": a.C_X, "C_Y": a.C_Y, "C_n": a.C_n}
        if a.model != "table" and any(v is not None for v in table.values()):
            given = next(k for k, v in table.items() if v is not None)
            raise ScenarioError(
                f"aerodynamics.{given} is only read with model = 'table', got model = {a.model!r}"
            )
        if a.model == "none":
            aero = NoAero()
        elif a.model == "table":
            missing = [k for k, v in table.items() if v is None]
            if missing:
                raise ScenarioError(
                    f"aerodynamics.{missing[0]} is required with model = 'table' (values of "
                    "the coefficient on a uniform sideslip grid over [-pi, pi])"
                )
            aero = TabulatedAero(C_X=tuple(a.C_X or ()), C_Y=tuple(a.C_Y or ()),
                                 C_n=tuple(a.C_n or ()))  # fmt: skip
        else:
            aero = DefaultAero(C_D0=a.C_D0, C_Y_fin=a.C_Y_fin, C_Y_cross=a.C_Y_cross,
                               C_n_fin=a.C_n_fin)  # fmt: skip
        c = f.controller
        plugins = tuple(_resolve_plugin(p, base) for p in f.plugins)
        for path in plugins:
            try:
                load_plugin(path)
            except PluginError as exc:
                raise ScenarioError(str(exc)) from None
        names = law_names()
        laws: dict[str, ControlLaw] = {}
        for name, section in (c.model_extra or {}).items():
            if name not in names:
                raise ScenarioError(
                    f"unknown key {f'controller.{name}'!r}: laws are {names} (value {section!r})"
                )
            if not isinstance(section, dict):
                raise ScenarioError(f"controller.{name} must be a table, got {section!r}")
            try:
                laws[name] = law_class(name).from_dict(section, where=f"controller.{name}")
            except ValueError as exc:
                raise ScenarioError(str(exc)) from None
        try:
            reference = reference_from_dict(f.reference, base=base)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        sim = f.simulation
        act = f.actuators
        layout = None
        if act.propeller is not None or act.fin is not None:
            act_section: dict[str, Any] = {}
            if act.name is not None:
                act_section["name"] = act.name
            if act.propeller is not None:
                act_section["propeller"] = act.propeller
            if act.fin is not None:
                act_section["fin"] = act.fin
            try:
                layout = ActuatorLayout.from_dict(act_section)
            except ValueError as exc:
                raise ScenarioError(str(exc)) from None
        elif act.name is not None:
            raise ScenarioError(
                f"actuators.name is only read with a layout ([[actuators.propeller]] or "
                f"[[actuators.fin]] tables), got name = {act.name!r} and none"
            )
        return cls(
            name=f.name,
            description=f.description,
            plant_preset=f.plant.preset,
            overrides=overrides,
            uncertainty=f.plant.uncertainty,
            altitude=f.plant.altitude,
            aero=aero,
            eta0=_vec3(f.initial.eta),
            nu0=_vec3(f.initial.nu),
            eta_d=_vec3(f.target.eta),
            duration=sim.duration,
            dt=sim.dt,
            substeps=sim.substeps,
            limits=Limits(
                tau_max=_vec3(f.actuators.tau_max),
                max_speed=sim.max_speed,
                max_yaw_rate=sim.max_yaw_rate,
            ),
            tolerances=Tolerances(position=f.metrics.position_tol, yaw=f.metrics.yaw_tol),
            output_every=f.output.every,
            controller=c.name,
            laws=laws,
            disturbance=Disturbance(
                tuple(
                    DisturbanceTerm(t.axis, t.amplitude, t.omega, t.phase)
                    for t in f.disturbance.terms
                ),
                scale=f.disturbance.scale,
            ),
            wind=_wind(f.wind, f.plant.altitude, base),
            uncertainty_model=_uncertainty_model(f.uncertainty),
            reference=reference,
            plugins=plugins,
            actuators=layout,
        )

    @classmethod
    def from_toml(cls, text: str, *, base: str | Path | None = None) -> Scenario:
        """Parse TOML text (see :meth:`to_toml`); ``plugins`` are relative to ``base``."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"malformed TOML: {exc}") from None
        return cls.from_dict(data, base=base)

    @classmethod
    def from_file(cls, path: str | Path) -> Scenario:
        """Read a scenario TOML file."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ScenarioError(f"scenario file not found: {str(p)!r}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"cannot read scenario file {str(p)!r}: {exc}") from None
        try:
            return cls.from_toml(text, base=p.resolve().parent)
        except ScenarioError as exc:
            raise ScenarioError(f"{p.name}: {exc}") from None


def _resolve_plugin(path: str, base: Path | None) -> str:
    """A plugin path of a scenario file, made absolute (relative to the file's folder)."""
    p = Path(path).expanduser()
    if not p.is_absolute() and base is not None:
        p = base / p
    return str(p.resolve())


def _vec3(values: list[float]) -> tuple[float, float, float]:
    return float(values[0]), float(values[1]), float(values[2])


def _uncertainty_model(u: _Uncertainty) -> UncertaintyModel:
    parameters: dict[str, ParameterDistribution] = {}
    for name, d in u.parameters.items():
        if d.distribution == "fixed":
            if d.fraction is not None:
                raise ScenarioError(
                    f"uncertainty.parameters.{name}.fraction is not used by a 'fixed' "
                    f"distribution, got {d.fraction!r}"
                )
            parameters[name] = ParameterDistribution("fixed", 0.0)
        elif d.fraction is None:
            raise ScenarioError(
                f"uncertainty.parameters.{name}.fraction is required for a "
                f"{d.distribution!r} distribution"
            )
        else:
            parameters[name] = ParameterDistribution(d.distribution, d.fraction)
    return UncertaintyModel(
        parameters=parameters,
        initial_eta=Dispersion(u.initial.distribution, _vec3(u.initial.eta)),
        initial_nu=Dispersion(u.initial.distribution, _vec3(u.initial.nu)),
        target_eta=Dispersion(u.target.distribution, _vec3(u.target.eta)),
    )


def _uncertainty_dict(model: UncertaintyModel) -> dict[str, Any]:
    params: dict[str, Any] = {}
    for name, d in model.parameters.items():
        params[name] = (
            {"distribution": "fixed"}
            if d.distribution == "fixed"
            else {"distribution": d.distribution, "fraction": d.fraction}
        )
    if model.initial_eta.distribution != model.initial_nu.distribution:
        raise ScenarioError(
            "uncertainty.initial: the file form has one distribution for eta and nu, got "
            f"{model.initial_eta.distribution!r} and {model.initial_nu.distribution!r}"
        )
    return {
        "parameters": params,
        "initial": {
            "distribution": model.initial_eta.distribution,
            "eta": list(model.initial_eta.scale),
            "nu": list(model.initial_nu.scale),
        },
        "target": {
            "distribution": model.target_eta.distribution,
            "eta": list(model.target_eta.scale),
        },
    }


def _yang2019(name: str, plant_preset: str) -> Scenario:
    return Scenario(
        name=name,
        description=(
            "Yang (2019), Section 4: +-15 % parameter uncertainty, lateral disturbance "
            "0.2 cos(pi t / 100) N, from (150 m, 50 m, 0.001 rad) at (8, 3, 0) to "
            f"(1800 m, 950 m, 0.86 rad) in 300 s; parameter preset {plant_preset!r}."
        ),
        plant_preset=plant_preset,
        uncertainty=0.15,
        altitude=20000.0,
        aero=DefaultAero(),
        eta0=(150.0, 50.0, 0.001),
        nu0=(8.0, 3.0, 0.0),
        eta_d=(1800.0, 950.0, 0.86),
        duration=300.0,
        dt=0.01,
        controller="fls-ftsmc",
        disturbance=yang2019_disturbance(),
    )


def _yang2019_wind() -> Scenario:
    base = _yang2019("yang2019-wind", "table1")
    return base.with_changes(
        description=(
            "Yang (2019), Section 4, in the wind: a 10 m/s mean wind along x and Dryden "
            "turbulence of sigma 1.5 m/s (MIL-F-8785C fig. 7, the 1e-4 exceedance level at "
            "20 km); otherwise as yang2019."
        ),
        wind=Wind((MeanWind((10.0, 0.0), where="wind"),), Turbulence(sigma=1.5)),
    )


def _stratosphere_ble() -> Scenario:
    base = _yang2019("stratosphere-ble", "table1")
    return base.with_changes(
        description=(
            "Station keeping at the origin for 24 h in an ERA5-trained wind field at 5,500 Pa "
            "(the Balloon Learning Environment's decoder, a field per run; needs the ble "
            "extra); the paper's airship (+-15 %) and laws, no other disturbance, dt 0.1 s."
        ),
        eta0=(0.0, 0.0, 0.0), nu0=(0.0, 0.0, 0.0), eta_d=(0.0, 0.0, 0.0),
        duration=86400.0, dt=0.1, disturbance=Disturbance(),
        wind=Wind((), None, FieldSpec("ble", 5500.0)), output_every=10.0,
    )  # fmt: skip


#: Every law's gains for ``haps20``, per mission, tuned by the procedure of
#: docs/station-keeping.md ("Gains for haps20").
HAPS20_GAINS = Path(__file__).with_name("actuators") / "haps20_gains.toml"
#: The missions the gains file holds: the paper's manoeuvre, and holding a station.
HAPS20_MISSIONS: tuple[str, ...] = ("manoeuvre", "station")


def haps20_laws(mission: str) -> dict[str, ControlLaw]:
    """The built-in laws with their ``haps20`` gains for a mission (:data:`HAPS20_GAINS`).

    Parameters
    ----------
    mission : {"manoeuvre", "station"}
        ``manoeuvre``: tuned on ``yang2019-physical``; ``station``: tuned holding a
        station in the wind (the ``station-*`` presets).

    Returns
    -------
    dict of str to ControlLaw
        Every built-in law of the file.

    Raises
    ------
    ValueError
        For another mission.
    """
    if mission not in HAPS20_MISSIONS:
        raise ValueError(f"haps20 mission must be one of {list(HAPS20_MISSIONS)}, got {mission!r}")
    return dict(_haps20_laws(mission))


@functools.cache
def _haps20_laws(mission: str) -> tuple[tuple[str, ControlLaw], ...]:
    """The gains file read and validated once per process and mission (the laws are
    frozen; every preset of haps20 is built from them)."""
    data = tomllib.loads(HAPS20_GAINS.read_text(encoding="utf-8"))[mission]["controller"]
    where = f"{HAPS20_GAINS.name}: {mission}.controller"
    return tuple(
        (name, law_class(name).from_dict(section, where=f"{where}.{name}"))
        for name, section in data.items()
    )


def _haps20(name: str, description: str, mission: str, **changes: Any) -> Scenario:
    """The physical airship (``haps20``: docs/actuators.md) with its three propellers and
    its own gains for every law for the mission (:func:`haps20_laws`), +-15 % parameter
    uncertainty, a 10 Hz controller."""
    from stratoship.actuators.haps20 import haps20_layout

    settings: dict[str, Any] = {
        "plant_preset": "haps20", "uncertainty": 0.15, "altitude": 20000.0,
        "aero": DefaultAero(), "actuators": haps20_layout(), "dt": 0.1, "controller": "pid",
        "disturbance": Disturbance(), "laws": haps20_laws(mission),
    }  # fmt: skip
    return Scenario(name=name, description=description, **{**settings, **changes})


def _yang2019_physical() -> Scenario:
    return _haps20(
        "yang2019-physical",
        "The paper's manoeuvre (150 m, 50 m, 0.001 rad) to (1800 m, 950 m, 0.86 rad) flown "
        "by the physical haps20 airship and its three 1 kN propellers through a reference "
        "model (v_max 5 m/s, a_max 0.05 m/s^2, r_max 0.02 rad/s) in 900 s; +-15 %. (Faster, "
        "the hull's Munk moment at the manoeuvre's 0.36 rad of sideslip exceeds the "
        "propellers' yaw authority: docs/station-keeping.md.)",
        "manoeuvre",
        eta0=(150.0, 50.0, 0.001), nu0=(0.0, 0.0, 0.0), eta_d=(1800.0, 950.0, 0.86),
        duration=900.0,
        reference=ReferenceModel(omega_n=0.05, zeta=1.0, v_max=5.0, a_max=0.05, r_max=0.02),
    )  # fmt: skip


def _station(
    name: str, description: str, wind: Wind, heading: float, *, vane: bool = False
) -> Scenario:
    """24 h on a 1 km watch circle at the origin, held at ``heading`` (rad): into the mean
    wind where it has one; with ``vane``, into the wind measured at the airship, the runs
    starting weathervaned (a wind that turns). (Across or with the wind the hull's Munk
    moment out-turns the propellers above a few m/s: docs/station-keeping.md.)"""
    pose = (0.0, 0.0, heading)
    circle = (
        WatchCircle(radius=1000.0, heading="wind", start_into_wind=True)
        if vane
        else WatchCircle(radius=1000.0)
    )
    return _haps20(
        name, description, "station", eta0=pose, nu0=(0.0, 0.0, 0.0), eta_d=pose,
        duration=86400.0, reference=circle, wind=wind, output_every=10.0,
    )  # fmt: skip


def _station_calm() -> Scenario:
    return _station(
        "station-calm",
        "Station keeping for 24 h within a 1 km watch circle: haps20 in a 5 m/s mean wind "
        "with light Dryden turbulence (sigma 0.5 m/s), nose into the wind; +-15 %.",
        Wind((MeanWind((5.0, 0.0), where="wind"),), Turbulence(sigma=0.5)),
        math.pi,
    )


def _station_windy() -> Scenario:
    return _station(
        "station-windy",
        "Station keeping for 24 h within a 1 km watch circle: haps20 in a 15 m/s mean wind "
        "with the 1 m/s diurnal tide, moderate Dryden turbulence (sigma 1.5 m/s) and two "
        "5 m/s 1-cosine gusts, nose into the mean wind; +-15 %.",
        Wind(
            (MeanWind((15.0, 0.0), where="wind"), Tide.preset("diurnal", where="wind.tides[0]"),
             Gust(start=20000.0, duration=600.0, amplitude=(0.0, 5.0), where="wind.gusts[0]"),
             Gust(start=60000.0, duration=600.0, amplitude=(5.0, 0.0), where="wind.gusts[1]")),
            Turbulence(sigma=1.5),
        ),
        math.pi,
    )  # fmt: skip


def _station_ble() -> Scenario:
    return _station(
        "station-ble",
        "Station keeping for 24 h within a 1 km watch circle: haps20 in an ERA5-trained wind "
        "field at 5,500 Pa (the Balloon Learning Environment's decoder, a field per run; "
        "needs the ble extra), the nose into the wind measured at the airship (filtered "
        "over 300 s; each airship starts weathervaned); +-15 %.",
        Wind((), None, FieldSpec("ble", 5500.0)),
        0.0,
        vane=True,
    )


_PRESETS = {
    "yang2019": lambda: _yang2019("yang2019", "table1"),
    "yang2019-plausible": lambda: _yang2019("yang2019-plausible", "plausible"),
    "yang2019-wind": _yang2019_wind,
    "stratosphere-ble": _stratosphere_ble,
    "yang2019-physical": _yang2019_physical,
    "station-calm": _station_calm,
    "station-windy": _station_windy,
    "station-ble": _station_ble,
}
PRESET_NAMES: tuple[str, ...] = tuple(_PRESETS)


def scenario_preset(name: str) -> Scenario:
    """Return a named scenario preset (:data:`PRESET_NAMES`).

    Raises
    ------
    ScenarioError
        If the name is unknown.
    """
    try:
        return _PRESETS[name]()
    except KeyError:
        raise ScenarioError(
            f"scenario must be one of {list(PRESET_NAMES)} or a .toml file, got {name!r}"
        ) from None
