"""References: what the airship is asked to follow, eta_d(t) with its first two derivatives.

A reference is a component of a scenario (its ``[reference]`` section). The engine reads it
as a table of ``eta_d, eta_d_dot, eta_d_ddot`` at the controller's sample times (it depends
on time only), and every law uses the tracking form ``e = eta - eta_d(t)``,
``e_dot = eta_dot - eta_d_dot(t)`` with the feed-forward ``eta_d_ddot``.

* :class:`FixedTarget` (``kind = "constant"``, the default): the scenario's target,
  ``eta_d_dot = eta_d_ddot = 0`` (the paper's positioning problem);
* :class:`Circle`: a circle of ``radius`` about the target, flown once per ``period``;
* :class:`Lemniscate`: Gerono's figure of eight about the target,
  ``x = A sin(w t)``, ``y = (A / 2) sin(2 w t)``;
* :class:`ReferenceModel` (``kind = "reference-model"``): from the airship's initial state
  to the target through Fossen's third-order filter with speed and acceleration limits
  (:mod:`stratoship.guidance_filter`);
* :class:`Waypoints`: a list of points flown in order through the same filter, then the
  target;
* :class:`FileTrajectory` (``kind = "trajectory"``): ``t, x, y[, psi]`` samples from a CSV
  file, a cubic spline through them;
* :class:`WatchCircle`: the target held (as ``constant``, the same bits), with the radius
  ``R`` of the circle the airship should stay within (for the metrics).

A path is laid out about the scenario's target (its ``origin``); a run whose target is
dispersed flies the same path shifted by its own offset. The heading is ``"tangent"`` (the
nose along the path, the way an airship flies it) or ``"fixed"`` (the target's heading).
The reference model and the waypoints start from the scenario's initial state (``eta0``,
``nu0``, given to :meth:`Reference.table`); waypoints and file trajectories are in the
earth frame (absolute coordinates, m), and the waypoints end at the target.
docs/guidance.md has the equations and the measured numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Final, Literal

import numpy as np
import numpy.typing as npt

from stratoship.control.base import number
from stratoship.guidance_filter import FilterLimits, fly

__all__ = [
    "REFERENCES",
    "VANE_MIN_WIND",
    "VANE_TIME_CONSTANT",
    "Circle",
    "FileTrajectory",
    "FixedTarget",
    "Lemniscate",
    "Reference",
    "ReferenceModel",
    "WatchCircle",
    "Waypoints",
    "reference_from_dict",
    "vane_gain",
]

FloatArray = npt.NDArray[np.float64]
Heading = Literal["tangent", "fixed"]


class Reference:
    """Base of the references: eta_d(t), eta_d_dot(t), eta_d_ddot(t) about an origin."""

    kind: ClassVar[str] = ""
    tracking: ClassVar[bool] = True
    #: Station keeping: the engine estimates the excursion's 95th percentile.
    station: ClassVar[bool] = False
    #: Whether :meth:`table` reads the run's initial state (``eta0``, ``nu0``).
    needs_start: ClassVar[bool] = False

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        """The reference at times ``t``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times, s.
        origin : array_like, shape (3,)
            The scenario's target (m, m, rad), about which the path is laid out.
        eta0 : array_like, shape (3,), optional
            The initial pose (m, m, rad); read by the references with ``needs_start``
            (the others ignore it).
        nu0 : array_like, shape (3,), optional
            The initial body velocity ``[u, v, r]`` (m/s, m/s, rad/s; default 0), read
            with ``eta0``.

        Returns
        -------
        numpy.ndarray, shape (n, 9)
            ``eta_d`` (m, m, rad), ``eta_d_dot`` (m/s, m/s, rad/s), ``eta_d_ddot``
            (m/s^2, m/s^2, rad/s^2) per row.
        """
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """The reference's TOML section."""
        raise NotImplementedError

    def check_horizon(self, duration: float) -> None:
        """Refuse a reference that is not defined over ``0 .. duration`` s (ValueError).

        Parameters
        ----------
        duration : float
            The simulation's horizon, s.
        """

    @classmethod
    def from_section(cls, values: Mapping[str, Any], *, base: Path | None = None) -> Reference:
        """The reference from its TOML section's keys (``kind`` removed).

        Parameters
        ----------
        values : mapping
            The section's keys and values.
        base : pathlib.Path, optional
            The scenario file's folder (for the kinds that read a file).

        Raises
        ------
        ValueError
            Naming the field and the value (unknown keys included).
        """
        fields = set(getattr(cls, "__dataclass_fields__", {}))
        for key, value in values.items():
            if key not in fields:
                raise ValueError(f"unknown key {f'reference.{key}'!r} (value {value!r})")
        try:
            return cls(**values)
        except TypeError as exc:
            raise ValueError(f"reference: {exc}") from None


@dataclass(frozen=True, slots=True)
class FixedTarget(Reference):
    """The scenario's target, held: ``eta_d(t) = eta_d``, zero rates (the default)."""

    kind: ClassVar[str] = "constant"
    tracking: ClassVar[bool] = False

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.zeros((times.shape[0], 9))
        out[:, 0:3] = np.asarray(origin, dtype=np.float64)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind}


def _heading(value: object) -> Heading:
    if value not in ("tangent", "fixed"):
        raise ValueError(f"reference.heading must be 'tangent' or 'fixed', got {value!r}")
    return value


@dataclass(frozen=True, slots=True)
class Circle(Reference):
    """A circle about the target, flown at constant speed ``2 pi radius / period``.

    Parameters
    ----------
    radius : float
        m (> 0).
    period : float
        Time of one lap, s (> 0).
    direction : {"ccw", "cw"}
        Counter-clockwise (seen from above, x north... in the x-y plane) or clockwise.
    heading : {"tangent", "fixed"}
        The nose along the path (``psi_d = theta +- pi/2``) or held at the target's heading.
    phase : float
        Angle of the starting point on the circle, rad.
    """

    kind: ClassVar[str] = "circle"
    radius: float = 500.0
    period: float = 600.0
    direction: Literal["ccw", "cw"] = "ccw"
    heading: Heading = "tangent"
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", number("reference.radius", self.radius, low=0.0))
        object.__setattr__(self, "period", number("reference.period", self.period, low=0.0))
        object.__setattr__(self, "phase", number("reference.phase", self.phase))
        if self.direction not in ("ccw", "cw"):
            raise ValueError(f"reference.direction must be 'ccw' or 'cw', got {self.direction!r}")
        object.__setattr__(self, "heading", _heading(self.heading))

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        o = np.asarray(origin, dtype=np.float64)
        sgn = 1.0 if self.direction == "ccw" else -1.0
        w = 2.0 * math.pi / self.period
        theta = self.phase + sgn * w * times
        c, s = np.cos(theta), np.sin(theta)
        R = self.radius
        out = np.zeros((times.shape[0], 9))
        out[:, 0] = o[0] + R * c
        out[:, 1] = o[1] + R * s
        out[:, 3] = -sgn * R * w * s
        out[:, 4] = sgn * R * w * c
        out[:, 6] = -R * w * w * c
        out[:, 7] = -R * w * w * s
        if self.heading == "tangent":
            out[:, 2] = theta + sgn * 0.5 * math.pi
            out[:, 5] = sgn * w
        else:
            out[:, 2] = o[2]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind, "radius": self.radius, "period": self.period,
            "direction": self.direction, "heading": self.heading, "phase": self.phase,
        }  # fmt: skip


@dataclass(frozen=True, slots=True)
class Lemniscate(Reference):
    """Gerono's lemniscate about the target: ``x = A sin(w t)``, ``y = (A / 2) sin(2 w t)``.

    Parameters
    ----------
    size : float
        Half-width ``A`` of the figure of eight, m (> 0).
    period : float
        Time of one figure, s (> 0); ``w = 2 pi / period``.
    heading : {"tangent", "fixed"}
        The nose along the path (``psi_d = atan2(y_dot, x_dot)``, never singular: the speed
        is at least ``A w / 2``) or held at the target's heading.
    """

    kind: ClassVar[str] = "lemniscate"
    size: float = 800.0
    period: float = 1200.0
    heading: Heading = "tangent"

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", number("reference.size", self.size, low=0.0))
        object.__setattr__(self, "period", number("reference.period", self.period, low=0.0))
        object.__setattr__(self, "heading", _heading(self.heading))

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        o = np.asarray(origin, dtype=np.float64)
        A = self.size
        w = 2.0 * math.pi / self.period
        s1, c1 = np.sin(w * times), np.cos(w * times)
        s2, c2 = np.sin(2.0 * w * times), np.cos(2.0 * w * times)
        out = np.zeros((times.shape[0], 9))
        out[:, 0] = o[0] + A * s1
        out[:, 1] = o[1] + 0.5 * A * s2
        xd, yd = A * w * c1, A * w * c2
        xdd, ydd = -A * w * w * s1, -2.0 * A * w * w * s2
        out[:, 3], out[:, 4] = xd, yd
        out[:, 6], out[:, 7] = xdd, ydd
        if self.heading == "tangent":
            v2 = xd * xd + yd * yd
            out[:, 2] = np.arctan2(yd, xd)
            out[:, 5] = (xd * ydd - yd * xdd) / v2
            # d/dt of psi_dot = (x' y''' - y' x''') / v^2 - 2 psi_dot (x' x'' + y' y'') / v^2
            xddd, yddd = -A * w**3 * c1, -4.0 * A * w**3 * c2
            out[:, 8] = (xd * yddd - yd * xddd) / v2 - 2.0 * out[:, 5] * (xd * xdd + yd * ydd) / v2
        else:
            out[:, 2] = o[2]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "size": self.size, "period": self.period,
                "heading": self.heading}  # fmt: skip


def _start(kind: str, eta0: npt.ArrayLike | None, nu0: npt.ArrayLike | None) -> FloatArray:
    """``[x, y, psi, x_dot, y_dot, psi_dot]`` at t = 0 from the initial pose and body velocity."""
    if eta0 is None:
        raise ValueError(f"reference.kind = {kind!r} starts from the initial pose: pass eta0")
    e = np.asarray(eta0, dtype=np.float64).reshape(3)
    n = np.zeros(3) if nu0 is None else np.asarray(nu0, dtype=np.float64).reshape(3)
    c, s = math.cos(e[2]), math.sin(e[2])
    return np.array([e[0], e[1], e[2], c * n[0] - s * n[1], s * n[0] + c * n[1], n[2]])


def _filter_fields(obj: Any) -> FilterLimits:
    """Validate and store the filter's five parameters of ``obj``; return them."""
    for name in ("omega_n", "zeta", "v_max", "a_max", "r_max"):
        object.__setattr__(obj, name, number(f"reference.{name}", getattr(obj, name), low=0.0))
    return FilterLimits(obj.omega_n, obj.zeta, obj.v_max, obj.a_max, obj.r_max)


@dataclass(frozen=True, slots=True)
class ReferenceModel(Reference):
    """From the airship's initial state to the target through the reference model.

    Fossen (2021) ch. 12's third-order filter per axis, with a speed limit on the
    horizontal velocity (2-D norm), an acceleration limit (2-D norm) and a yaw-rate limit
    (:mod:`stratoship.guidance_filter`). The filter starts at the scenario's initial pose
    with the airship's initial velocity (a speed above ``v_max`` scaled back to it) and zero
    acceleration, so the run starts with no tracking error; it ends at the target, the
    heading turned the short way (the smallest signed angle).

    Parameters
    ----------
    omega_n : float
        Natural frequency, rad/s (> 0).
    zeta : float
        Relative damping (> 0).
    v_max : float
        Horizontal speed limit, m/s (> 0).
    a_max : float
        Horizontal acceleration limit, m/s^2 (> 0).
    r_max : float
        Yaw-rate limit, rad/s (> 0).
    """

    kind: ClassVar[str] = "reference-model"
    needs_start: ClassVar[bool] = True
    omega_n: float = 0.1
    zeta: float = 1.0
    v_max: float = 20.0
    a_max: float = 0.5
    r_max: float = 0.05

    def __post_init__(self) -> None:
        _filter_fields(self)

    @property
    def limits(self) -> FilterLimits:
        """The filter's parameters."""
        return FilterLimits(self.omega_n, self.zeta, self.v_max, self.a_max, self.r_max)

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        o = np.asarray(origin, dtype=np.float64).reshape(3)
        start = _start(self.kind, eta0, nu0)
        return fly(t, start, o[None, 0:2], float(o[2]), self.limits, heading="fixed")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "omega_n": self.omega_n, "zeta": self.zeta,
                "v_max": self.v_max, "a_max": self.a_max, "r_max": self.r_max}  # fmt: skip


@dataclass(frozen=True, slots=True)
class Waypoints(Reference):
    """Waypoints flown in order through the reference model, then the target.

    The filter (:class:`ReferenceModel`'s) heads for ``points[0]``; when its own position
    comes within ``acceptance`` of the current point it switches to the next, and after the
    last point to the scenario's target, where it stops. Between points it flies at
    ``min(v_max, k_p * distance still to fly along the legs)``, so it slows down only for the
    target; corners are rounded by ``a_max`` (a turn of radius about ``v_max^2 / a_max``).
    The switching reads the reference's state, not the airship's, so the table depends on
    time and the run's start only.

    Parameters
    ----------
    points : sequence of (float, float)
        Waypoints ``[x, y]`` in the earth frame, m (at least one).
    acceptance : float
        Acceptance radius, m (> 0).
    heading : {"tangent", "fixed"}
        The nose along the current leg (the bearing from the previous point, or the start,
        to the current one; the target's heading once within ``acceptance`` of the target)
        or the target's heading throughout.
    omega_n, zeta, v_max, a_max, r_max : float
        The filter's parameters, as :class:`ReferenceModel`'s.
    """

    kind: ClassVar[str] = "waypoints"
    needs_start: ClassVar[bool] = True
    points: tuple[tuple[float, float], ...] = ()
    acceptance: float = 50.0
    heading: Heading = "tangent"
    omega_n: float = 0.1
    zeta: float = 1.0
    v_max: float = 20.0
    a_max: float = 0.5
    r_max: float = 0.05

    def __post_init__(self) -> None:
        raw = self.points
        if isinstance(raw, str | bytes) or not hasattr(raw, "__len__") or len(raw) == 0:
            raise ValueError(f"reference.points must be a non-empty list of [x, y], got {raw!r}")
        pts: list[tuple[float, float]] = []
        for i, p in enumerate(raw):
            if isinstance(p, str | bytes) or not hasattr(p, "__len__") or len(p) != 2:
                raise ValueError(f"reference.points[{i}] must be [x, y] (m), got {p!r}")
            pts.append((number(f"reference.points[{i}][0]", p[0]),
                        number(f"reference.points[{i}][1]", p[1])))  # fmt: skip
        object.__setattr__(self, "points", tuple(pts))
        object.__setattr__(
            self, "acceptance", number("reference.acceptance", self.acceptance, low=0.0)
        )
        object.__setattr__(self, "heading", _heading(self.heading))
        _filter_fields(self)

    @property
    def limits(self) -> FilterLimits:
        """The filter's parameters."""
        return FilterLimits(self.omega_n, self.zeta, self.v_max, self.a_max, self.r_max)

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        o = np.asarray(origin, dtype=np.float64).reshape(3)
        start = _start(self.kind, eta0, nu0)
        pts = np.vstack([np.array(self.points, dtype=np.float64), o[None, 0:2]])
        return fly(t, start, pts, float(o[2]), self.limits, heading=self.heading,
                   acceptance=self.acceptance)  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "points": [list(p) for p in self.points],
                "acceptance": self.acceptance, "heading": self.heading,
                "omega_n": self.omega_n, "zeta": self.zeta, "v_max": self.v_max,
                "a_max": self.a_max, "r_max": self.r_max}  # fmt: skip

    @classmethod
    def from_section(cls, values: Mapping[str, Any], *, base: Path | None = None) -> Reference:
        values = dict(values)
        if "points" not in values:
            raise ValueError("reference.points is required with kind = 'waypoints'")
        return super(Waypoints, cls).from_section(values, base=base)


#: The columns of a trajectory file (``psi`` optional).
TRAJECTORY_COLUMNS: Final[tuple[str, ...]] = ("t", "x", "y", "psi")


def _samples(name: str, values: object) -> FloatArray:
    """A 1-D array of finite floats, or ValueError naming ``name``."""
    if isinstance(values, str | bytes) or values is None:
        raise ValueError(f"{name} must be a sequence of numbers, got {values!r}")
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of numbers, got {values!r}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name} must be finite, got {name}[{bad[0]}] = {float(arr[bad[0]])!r}")
    return arr


@dataclass(frozen=True, slots=True)
class FileTrajectory(Reference):
    """A given trajectory: samples ``t, x, y[, psi]`` through a cubic spline.

    ``x(t)``, ``y(t)`` and (with the samples' heading, unwrapped first) ``psi(t)`` are
    ``scipy.interpolate.CubicSpline`` interpolants (not-a-knot ends), exact at the samples;
    ``eta_d_dot`` and ``eta_d_ddot`` are the spline's own derivatives. The samples are in
    the earth frame (absolute coordinates, m, rad), and must cover the horizon
    (:meth:`check_horizon`); nothing is extrapolated.

    Parameters
    ----------
    t : sequence of float, shape (n,)
        Sample times, s: finite, strictly increasing, n >= 2.
    x, y : sequence of float, shape (n,)
        Position, m.
    psi : sequence of float, shape (n,), optional
        Heading, rad.
    heading : {"tangent", "fixed"}, optional
        Without ``psi``: the nose along the path (``atan2(y_dot, x_dot)``; the path must
        never stop) or the target's heading (the default). With ``psi``: not given.
    source : str
        The file the samples came from (``""`` if given inline); written back by
        :meth:`to_dict`.
    """

    kind: ClassVar[str] = "trajectory"
    t: tuple[float, ...] = ()
    x: tuple[float, ...] = ()
    y: tuple[float, ...] = ()
    psi: tuple[float, ...] | None = None
    heading: Heading | None = None
    source: str = ""
    _splines: tuple[Any, ...] = field(default=(), init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        where = f"reference ({self.source})" if self.source else "reference"
        cols = {"t": self.t, "x": self.x, "y": self.y}
        if self.psi is not None:
            cols["psi"] = self.psi
        arrays = {k: _samples(f"{where}.{k}", v) for k, v in cols.items()}
        tk = arrays["t"]
        if tk.shape[0] < 2:
            raise ValueError(f"{where}.t needs at least 2 samples, got {tk.shape[0]}")
        for k, arr in arrays.items():
            if arr.shape[0] != tk.shape[0]:
                raise ValueError(
                    f"{where}.{k} must have as many samples as t ({tk.shape[0]}), "
                    f"got {arr.shape[0]}"
                )
        bad = np.flatnonzero(np.diff(tk) <= 0.0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(
                f"{where}.t must be strictly increasing, got t[{i}] = {float(tk[i])!r} after "
                f"t[{i - 1}] = {float(tk[i - 1])!r}"
            )
        if self.heading is not None:
            _heading(self.heading)
            if self.psi is not None:
                raise ValueError(
                    f"reference.heading = {self.heading!r} with a psi column: the samples "
                    "give the heading; drop one"
                )
        for k, arr in arrays.items():
            object.__setattr__(self, k, tuple(float(v) for v in arr))
        splines = [CubicSpline(tk, arrays["x"]), CubicSpline(tk, arrays["y"])]
        if self.psi is not None:
            splines.append(CubicSpline(tk, np.unwrap(arrays["psi"])))
        object.__setattr__(self, "_splines", tuple(splines))
        if self.heading == "tangent":
            fine = np.linspace(tk[0], tk[-1], 20 * tk.shape[0] + 1)
            speed = np.hypot(splines[0](fine, 1), splines[1](fine, 1))
            i = int(np.argmin(speed))
            if speed[i] < 1e-3:
                raise ValueError(
                    f"reference.heading = 'tangent' needs a path that never stops; {where} "
                    f"moves at {float(speed[i]):.3g} m/s at t = {float(fine[i]):.6g} s"
                )

    @classmethod
    def from_file(
        cls, path: str | Path, *, heading: Heading | None = None, where: str = "reference.file"
    ) -> FileTrajectory:
        """Read the samples from a CSV file.

        UTF-8 text with a header row naming the columns ``t`` (s), ``x``, ``y`` (m) and
        optionally ``psi`` (rad), in any order; any other column is refused. Lines starting
        with ``#`` are comments.

        Parameters
        ----------
        path : str or pathlib.Path
            The file.
        heading : {"tangent", "fixed"}, optional
            As the class's (only without a ``psi`` column).
        where : str
            The scenario field, for messages.

        Returns
        -------
        FileTrajectory
            With ``source = str(path)``.

        Raises
        ------
        ValueError
            One line naming the field and the file: missing or unreadable file, missing or
            unknown columns, non-numeric or non-finite values, fewer than two samples,
            times not strictly increasing.
        """
        import io

        import pandas as pd

        p = Path(path)
        label = f"{where} {str(p)!r}"
        if not p.is_file():
            raise ValueError(f"{label}: no such file")
        try:
            text = p.read_bytes().decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{label}: not UTF-8 text (byte {exc.start})") from None
        except OSError as exc:
            raise ValueError(f"{label}: cannot be read ({exc})") from None
        try:
            frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False,
                                comment="#", skipinitialspace=True)  # fmt: skip
        except pd.errors.EmptyDataError:
            raise ValueError(f"{label}: empty, needs a header row t,x,y[,psi]") from None
        except (pd.errors.ParserError, ValueError) as exc:
            raise ValueError(f"{label}: not a CSV table ({str(exc).splitlines()[0]})") from None
        header = [str(c).strip() for c in frame.columns]
        frame.columns = pd.Index(header)
        missing = [c for c in TRAJECTORY_COLUMNS[:3] if c not in header]
        extra = [c for c in header if c not in TRAJECTORY_COLUMNS]
        if missing or extra or len(set(header)) != len(header):
            raise ValueError(
                f"{label}: the header must name the columns t, x, y and optionally psi (any "
                f"order), got {header}"
            )
        cols: dict[str, FloatArray] = {}
        for col in header:
            raw = frame[col].astype(str).str.strip()
            values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64)
            bad = np.flatnonzero(np.isnan(values))
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"{label}: column {col} row {i + 1} is not a number, got {raw.iloc[i]!r}"
                )
            cols[col] = values
        try:
            return cls(t=tuple(cols["t"]), x=tuple(cols["x"]), y=tuple(cols["y"]),
                       psi=tuple(cols["psi"]) if "psi" in cols else None, heading=heading,
                       source=str(p))  # fmt: skip
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None

    @classmethod
    def from_section(cls, values: Mapping[str, Any], *, base: Path | None = None) -> Reference:
        values = dict(values)
        if "file" in values:
            extra = [k for k in values if k not in ("file", "heading")]
            if extra:
                raise ValueError(
                    f"unknown key {f'reference.{extra[0]}'!r} with a trajectory file "
                    f"(value {values[extra[0]]!r}); the file holds the samples"
                )
            raw = values["file"]
            if not isinstance(raw, str) or not raw:
                raise ValueError(f"reference.file must be a file path, got {raw!r}")
            path = Path(raw)
            path = path if path.is_absolute() or base is None else base / path
            return cls.from_file(path, heading=values.get("heading"))
        if "t" not in values:
            raise ValueError("reference.file is required with kind = 'trajectory' (or t, x, y)")
        if "source" in values:
            raise ValueError(f"unknown key 'reference.source' (value {values['source']!r})")
        return super(FileTrajectory, cls).from_section(
            {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()}, base=base
        )

    @property
    def span(self) -> tuple[float, float]:
        """``(t_0, t_last)``: the times the samples cover, s."""
        return (self.t[0], self.t[-1])

    def check_horizon(self, duration: float) -> None:
        t0, t1 = self.span
        d = float(duration)
        if t0 > 0.0 or t1 < d:
            src = f" ({self.source})" if self.source else ""
            raise ValueError(
                f"reference.file{src} covers t = {t0:.10g}..{t1:.10g} s, the simulation "
                f"needs 0..{d:.10g} s"
            )

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        o = np.asarray(origin, dtype=np.float64).reshape(3)
        t0, t1 = self.span
        if times.size and (times.min() < t0 or times.max() > t1):
            raise ValueError(
                f"reference.file covers t = {t0:.10g}..{t1:.10g} s, asked for "
                f"{float(times.min()):.10g}..{float(times.max()):.10g} s"
            )
        sx, sy = self._splines[0], self._splines[1]
        out = np.zeros((times.shape[0], 9))
        for j, sp in ((0, sx), (1, sy)):
            out[:, j], out[:, 3 + j], out[:, 6 + j] = sp(times), sp(times, 1), sp(times, 2)
        if self.psi is not None:
            sp = self._splines[2]
            out[:, 2], out[:, 5], out[:, 8] = sp(times), sp(times, 1), sp(times, 2)
        elif self.heading == "tangent":
            xd, yd, xdd, ydd = out[:, 3], out[:, 4], out[:, 6], out[:, 7]
            xddd, yddd = sx(times, 3), sy(times, 3)
            v2 = xd * xd + yd * yd
            out[:, 2] = np.unwrap(np.arctan2(yd, xd))
            out[:, 5] = (xd * ydd - yd * xdd) / v2
            out[:, 8] = (xd * yddd - yd * xddd) / v2 - 2.0 * out[:, 5] * (xd * xdd + yd * ydd) / v2
        else:
            out[:, 2] = o[2]
        return out

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind}
        if self.source:
            out["file"] = self.source
        else:
            out.update({"t": list(self.t), "x": list(self.x), "y": list(self.y)})
            if self.psi is not None:
                out["psi"] = list(self.psi)
        if self.heading is not None:
            out["heading"] = self.heading
        return out


#: The headings a watch circle can hold: the target's, or into the wind.
WatchHeading = Literal["fixed", "wind"]
#: Below this filtered wind speed (m/s) a weathervaning heading is held where it is: the
#: direction of a near calm is noise.
VANE_MIN_WIND: Final = 0.5
#: A weathervaning watch circle's default wind-filter time constant, s.
VANE_TIME_CONSTANT: Final = 300.0


@dataclass(frozen=True, slots=True)
class WatchCircle(Reference):
    """Station keeping: the target held (as :class:`FixedTarget`), within a radius ``R``.

    The airship is asked to hold the target's position exactly; ``radius`` is the watch
    circle the station-keeping metric (the fraction of time within ``R`` of the target)
    and the plots read (:attr:`stratoship.Scenario.watch_radius`).

    The heading held is the target's (``heading = "fixed"``; the engine runs it as a
    constant target, bit for bit) or into the wind (``heading = "wind"``, weathervaning:
    Fossen & Strand 2001's weather-optimal heading, with the wind measured at the
    airship). A weathervaning watch circle low-passes the earth-frame wind the airship
    meets at each sample ``k`` (turbulence included, as an air-data system with GPS
    measures it), ``w_f <- w_f + a (w_k - w_f)`` with ``a = 1 - exp(-dt / T)`` and
    ``w_f = w_0`` at the first sample, and from the next sample on asks for the heading
    ``psi_d = atan2(-w_f,y, -w_f,x)``, the nose into the filtered wind (held where
    ``|w_f| <`` :data:`VANE_MIN_WIND`). The first sample's heading is the target's. The
    reference's rates are zero: it moves over ``T``, far slower than the yaw loop.

    Parameters
    ----------
    radius : float
        The watch circle's radius ``R``, m (> 0).
    heading : {"fixed", "wind"}
        The heading held: the target's (default) or into the filtered wind.
    heading_time_constant : float
        The wind filter's time constant ``T``, s (> 0; default 300 s: it follows the
        tides and the turning of a weather system, not the turbulence). Read with
        ``heading = "wind"`` only.
    start_into_wind : bool
        With ``heading = "wind"``: the runs start weathervaned, as an airship arrives on
        station. Each run's initial heading and target heading
        (:func:`stratoship.simulate.draw`) become the nose into the wind at its start
        point at ``t = 0`` (the uniform parts and the field, not the turbulence; kept
        where that wind is below :data:`VANE_MIN_WIND`). Default false: the scenario's
        headings. (A :class:`stratoship.Stepper` starts from the scenario's heading.)
    """

    kind: ClassVar[str] = "watch-circle"
    tracking: ClassVar[bool] = False
    station: ClassVar[bool] = True
    radius: float
    heading: WatchHeading = "fixed"
    heading_time_constant: float = VANE_TIME_CONSTANT
    start_into_wind: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", number("reference.radius", self.radius, low=0.0))
        if self.heading not in ("fixed", "wind"):
            raise ValueError(f"reference.heading must be 'fixed' or 'wind', got {self.heading!r}")
        object.__setattr__(
            self, "heading_time_constant",
            number("reference.heading_time_constant", self.heading_time_constant, low=0.0),
        )  # fmt: skip
        if not isinstance(self.start_into_wind, bool):
            raise ValueError(
                f"reference.start_into_wind must be true or false, got {self.start_into_wind!r}"
            )
        if self.start_into_wind and not self.vane:
            raise ValueError(
                "reference.start_into_wind = true needs reference.heading = 'wind', got "
                f"heading = {self.heading!r}"
            )

    @property
    def vane(self) -> bool:
        """Whether the heading weathervanes (``heading = "wind"``)."""
        return self.heading == "wind"

    def table(
        self, t: npt.ArrayLike, origin: npt.ArrayLike, *, eta0: npt.ArrayLike | None = None,
        nu0: npt.ArrayLike | None = None,
    ) -> FloatArray:  # fmt: skip
        """The target, held (a weathervaning heading is the engine's, from the wind)."""
        return FixedTarget().table(t, origin)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "radius": self.radius}
        if self.vane:
            out["heading"] = self.heading
        if self.vane or self.heading_time_constant != VANE_TIME_CONSTANT:  # given: written
            out["heading_time_constant"] = self.heading_time_constant
        if self.start_into_wind:
            out["start_into_wind"] = True
        return out

    @classmethod
    def from_section(cls, values: Mapping[str, Any], *, base: Path | None = None) -> Reference:
        if "radius" not in values:
            raise ValueError("reference.radius (m) is required with kind = 'watch-circle'")
        return super(WatchCircle, cls).from_section(values, base=base)


def vane_gain(reference: Reference, dt: float) -> float:
    """The weathervane filter's gain ``a = 1 - exp(-dt / T)`` per sample of ``dt`` s, or 0
    for a reference that does not weathervane (what the engine reads as "off").

    Parameters
    ----------
    reference : Reference
    dt : float
        The controller's sample time, s.

    Returns
    -------
    float
        In (0, 1) for a weathervaning :class:`WatchCircle`, else 0.
    """
    if isinstance(reference, WatchCircle) and reference.vane:
        return -math.expm1(-dt / reference.heading_time_constant)
    return 0.0


#: The references by their ``kind``.
REFERENCES: Final[dict[str, type[Reference]]] = {
    cls.kind: cls
    for cls in (
        FixedTarget,
        Circle,
        Lemniscate,
        ReferenceModel,
        Waypoints,
        FileTrajectory,
        WatchCircle,
    )
}


def reference_from_dict(data: Mapping[str, Any], *, base: Path | None = None) -> Reference:
    """A reference from its TOML section (``kind`` and the kind's fields).

    Parameters
    ----------
    data : mapping
        The ``[reference]`` section.
    base : pathlib.Path, optional
        The scenario file's folder: a trajectory ``file`` is relative to it (default the
        working folder).

    Raises
    ------
    ValueError
        Naming the field and the value.
    """
    values = dict(data)
    kind = values.pop("kind", "constant")
    if kind not in REFERENCES:
        raise ValueError(f"reference.kind must be one of {sorted(REFERENCES)}, got {kind!r}")
    return REFERENCES[kind].from_section(values, base=base)
