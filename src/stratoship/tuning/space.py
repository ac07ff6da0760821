"""The search space of a study: a law's tunable gains, their ranges and scales.

A law declares what may be tuned (:attr:`stratoship.control.ControlLaw.tunable`); a study
searches those gains, or the ones ``--gains`` names, in the declared ranges or the ones
``--range`` gives. A three-valued gain is searched per axis (parameters ``alpha.x``,
``alpha.y``, ``alpha.psi``), or as one value for all three axes with ``--shared``
(parameter ``alpha``). Every other gain keeps the scenario's value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from stratoship.control.base import AXES, ControlLaw, Tunable
from stratoship.control.registry import law_class

__all__ = ["Dimension", "SearchSpace", "gain_value", "parse_range"]


@dataclass(frozen=True)
class Dimension:
    """One searched parameter.

    Attributes
    ----------
    param : str
        Its name in the study (``alpha.x``, or ``alpha`` for a scalar or shared gain).
    gain : str
        The law's parameter it sets.
    axis : int or None
        The axis of a three-valued gain it sets (None: every axis, or a scalar gain).
    low, high : float
        Its range.
    log : bool
        Whether it is searched on a log scale.
    """

    param: str
    gain: str
    axis: int | None
    low: float
    high: float
    log: bool


def parse_range(text: str) -> tuple[str, float, float]:
    """``"NAME=LOW:HIGH"`` (``--range``) as ``(NAME, LOW, HIGH)``.

    Raises
    ------
    ValueError
        Naming the text, if it is not of that form.
    """
    name, sep, rest = text.partition("=")
    low, sep2, high = rest.partition(":")
    try:
        if not (sep and sep2 and name.strip()):
            raise ValueError
        return name.strip(), float(low), float(high)
    except ValueError:
        raise ValueError(
            f"--range must be NAME=LOW:HIGH (e.g. alpha=0.01:1), got {text!r}"
        ) from None


def gain_value(base: Mapping[str, Any], gain: str) -> Any:
    """The value of ``gain`` in a law's section: a key, or ``table.key`` in a nested table.

    Parameters
    ----------
    base : mapping
        A law's TOML section (:meth:`stratoship.control.ControlLaw.to_dict`).
    gain : str
        ``alpha``, or ``fls.gamma_W``.

    Returns
    -------
    Any
        The value (a number, or a list of three).
    """
    value: Any = base
    for part in gain.split("."):
        value = value[part]
    return value


def _has(base: Mapping[str, Any], gain: str) -> bool:
    try:
        value = gain_value(base, gain)
    except (KeyError, TypeError):
        return False
    return not isinstance(value, Mapping)


def _names(base: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Every gain of a section, nested tables' as ``table.key``."""
    out: list[str] = []
    for k, v in base.items():
        out += _names(v, f"{prefix}{k}.") if isinstance(v, Mapping) else [f"{prefix}{k}"]
    return sorted(out)


def _split(base: Mapping[str, Any], name: str) -> tuple[str, str]:
    """``--range`` NAME as (gain, axis name): ``alpha.psi`` is alpha's yaw axis,
    ``fls.gamma_W`` the gain of a nested table, ``fls.x.psi`` an axis of one."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        gain = ".".join(parts[:n])
        if _has(base, gain):
            return gain, ".".join(parts[n:])
    return parts[0], ".".join(parts[1:])


def _copy(base: Mapping[str, Any]) -> dict[str, Any]:
    return {
        k: _copy(v) if isinstance(v, Mapping) else (list(v) if isinstance(v, list) else v)
        for k, v in base.items()
    }


@dataclass(frozen=True)
class SearchSpace:
    """The gains of one law that a study searches.

    Parameters
    ----------
    law : str
        The law's name.
    base : mapping
        The law's TOML section in the scenario (:meth:`ControlLaw.to_dict`): the values of
        every gain not searched, and the "defaults" trial.
    dimensions : tuple of Dimension
    """

    law: str
    base: Mapping[str, Any]
    dimensions: tuple[Dimension, ...]

    @classmethod
    def build(
        cls,
        law: ControlLaw,
        *,
        gains: Sequence[str] | None = None,
        ranges: Sequence[tuple[str, float, float]] = (),
        shared: bool = False,
        log: bool | None = None,
    ) -> SearchSpace:
        """The space of ``law`` (its scenario gains), restricted and re-ranged as asked.

        Parameters
        ----------
        law : ControlLaw
            The law with the scenario's gains.
        gains : sequence of str, optional
            The gains to search (default: every one the law declares tunable).
        ranges : sequence of (name, low, high)
            Ranges replacing the declared ones; ``name`` is a gain (every axis) or
            ``gain.axis`` (``alpha.psi``); a gain of a nested table is ``table.gain``
            (``fls.gamma_W``). A gain not declared tunable but given a range is searched too.
        shared : bool
            One value for the three axes of a three-valued gain.
        log : bool, optional
            Force the scale of every dimension (default: each gain's declared scale).

        Raises
        ------
        ValueError
            On a law with nothing to tune, an unknown gain, an empty range or a log-scale
            range through zero, naming it.
        """
        cls_ = type(law)
        base = law.to_dict()
        declared: dict[str, Tunable] = dict(cls_.tunable)
        per_gain: dict[str, dict[int | None, tuple[float, float]]] = {}
        for name, lo, hi in ranges:
            gain, axis_name = _split(base, name)
            if not _has(base, gain):
                raise ValueError(
                    f"--range: {law.name} has no gain {gain!r}; its gains: {_names(base)}"
                )
            axis: int | None = None
            if axis_name:
                if axis_name not in AXES or not isinstance(gain_value(base, gain), list):
                    raise ValueError(f"--range: {name!r} names no axis of {gain} (axes {AXES})")
                axis = AXES.index(axis_name)
            per_gain.setdefault(gain, {})[axis] = (lo, hi)
        chosen = (
            list(gains) if gains else list(declared) + [g for g in per_gain if g not in declared]
        )
        if not chosen:
            raise ValueError(
                f"law {law.name!r} declares no tunable gains; give --range NAME=LOW:HIGH"
            )
        dims: list[Dimension] = []
        for gain in dict.fromkeys(chosen):
            if not _has(base, gain):
                raise ValueError(
                    f"--gains: {law.name} has no gain {gain!r}; its gains: {_names(base)}"
                )
            value = gain_value(base, gain)
            if isinstance(value, bool) or not isinstance(value, list | int | float):
                raise ValueError(f"--gains: {law.name}.{gain} is not a number, cannot be tuned")
            n_axes = len(value) if isinstance(value, list) else 1
            spec = declared.get(gain)
            given = per_gain.get(gain, {})
            scale = spec.log if spec is not None else True
            if log is not None:
                scale = log
            if spec is None and None not in given and len(given) < n_axes:
                raise ValueError(
                    f"--gains: {law.name}.{gain} has no declared range; "
                    f"give --range {gain}=LOW:HIGH"
                )
            declared_bounds = (spec.bounds(n_axes, name=gain) if spec is not None
                               else [given.get(None, (math.nan, math.nan))] * n_axes)  # fmt: skip
            bounds = [given.get(i, given.get(None, declared_bounds[i])) for i in range(n_axes)]
            if shared and n_axes == 3:
                lows, highs = [b[0] for b in bounds], [b[1] for b in bounds]
                bounds = [given.get(None, (min(lows), max(highs)))]
            for i, (lo, hi) in enumerate(bounds):
                axis = None if len(bounds) == 1 else i
                param = gain if axis is None else f"{gain}.{AXES[axis]}"
                Tunable(lo, hi, scale).bounds(1, name=param)  # validates: names the param
                dims.append(Dimension(param, gain, axis, float(lo), float(hi), scale))
        return cls(law.name, base, tuple(dims))

    def defaults(self) -> dict[str, float] | None:
        """The scenario's gains as a point of the space, or None if outside it (or a shared
        dimension whose axes differ)."""
        point: dict[str, float] = {}
        for d in self.dimensions:
            value = gain_value(self.base, d.gain)
            if isinstance(value, list):
                values = value if d.axis is None else [value[d.axis]]
                if len(set(values)) != 1:
                    return None
                v = float(values[0])
            else:
                v = float(value)
            if not d.low <= v <= d.high:
                return None
            point[d.param] = v
        return point

    def section(self, point: Mapping[str, float]) -> dict[str, Any]:
        """The law's TOML section with a point's gains in place."""
        out = _copy(self.base)
        for d in self.dimensions:
            v = float(point[d.param])
            *outer, key = d.gain.split(".")
            table = out
            for part in outer:  # a gain of a nested table (fls.gamma_W)
                table = table[part]
            if isinstance(table[key], list):
                if d.axis is None:
                    table[key] = [v] * len(table[key])
                else:
                    table[key][d.axis] = v
            else:
                table[key] = v
        return out

    def build_law(self, point: Mapping[str, float]) -> ControlLaw:
        """The law with a point's gains.

        Raises
        ------
        ValueError
            If the law rejects the gains (its own validation, naming the field).
        """
        return law_class(self.law).from_dict(self.section(point))
