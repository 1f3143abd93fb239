"""Road surfaces (Burckhardt tyre-road friction) and road layouts by position and side.

Burckhardt model, longitudinal slip s in [0, 1] (positive in braking):
    mu(s) = c1 * (1 - exp(-c2 * s)) - c3 * s
Coefficients: Burckhardt, M. (1993), Fahrwerktechnik: Radschlupf-Regelsysteme, Vogel, as tabulated
in Kiencke, U. and Nielsen, L. (2005), Automotive Control Systems, 2nd ed., Springer, Table 7.2
(the wet cobblestone c1 is the commonly quoted 0.4004).

Road frame: x along the initial heading, y to the left, origin at the bus CG at t = 0. A split
road has the ``left`` surface at y >= 0 and ``right`` at y < 0; a transition has ``first`` for
x < at_m and ``second`` from at_m on. Each wheel queries the surface under its own contact patch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any


@dataclass(frozen=True)
class Surface:
    """One surface: Burckhardt coefficients and its peak (k = mu_peak at lambda_peak)."""

    name: str
    c1: float
    c2: float
    c3: float

    @cached_property
    def burckhardt(self) -> tuple[float, float, float, float, float]:
        """(c1, c2, c3, c1 * c2, mu(1)): what the plant's tyre loop needs, computed once."""
        return (self.c1, self.c2, self.c3, self.c1 * self.c2, self.mu(1.0))

    @property
    def lambda_peak(self) -> float:
        """Slip of maximum mu. With c3 = 0 (ice) mu never falls: the slip at 99 % of c1."""
        if self.c3 <= 0.0:
            return math.log(100.0) / self.c2
        return min(1.0, math.log(self.c1 * self.c2 / self.c3) / self.c2)

    @property
    def mu_peak(self) -> float:
        """k, the maximum of mu over slip (with c3 = 0 the supremum, mu(1))."""
        return self.mu(1.0) if self.c3 <= 0.0 else self.mu(self.lambda_peak)

    @property
    def mu_locked(self) -> float:
        """mu(s = 1), the sliding friction of a locked wheel."""
        return self.mu(1.0)

    def mu(self, slip: float) -> float:
        """Friction coefficient at |slip| (clipped to [0, 1])."""
        s = min(abs(slip), 1.0)
        return self.c1 * (1.0 - math.exp(-self.c2 * s)) - self.c3 * s


SURFACES: dict[str, Surface] = {
    s.name: s
    for s in (
        Surface("dry_asphalt", 1.2801, 23.99, 0.52),
        Surface("wet_asphalt", 0.857, 33.822, 0.347),
        Surface("dry_concrete", 1.1973, 25.168, 0.5373),
        Surface("dry_cobblestone", 1.3713, 6.4565, 0.6691),
        Surface("wet_cobblestone", 0.4004, 33.7080, 0.1204),
        Surface("snow", 0.1946, 94.129, 0.0646),
        Surface("ice", 0.05, 306.39, 0.0),
    )
}


class RoadError(ValueError):
    """A road spec is malformed (the message names the key)."""


def surface(name: str) -> Surface:
    try:
        return SURFACES[name]
    except (KeyError, TypeError):
        raise RoadError(f"unknown surface {name!r}; known: {', '.join(sorted(SURFACES))}") from None


@dataclass(frozen=True)
class Road:
    """A road layout. ``kind`` is uniform | split | transition.

    uniform: ``a`` everywhere. split: ``a`` left (y >= 0), ``b`` right. transition: ``a`` for
    x < at_m, ``b`` beyond.
    """

    kind: str
    a: Surface
    b: Surface
    at_m: float = 0.0

    def surface_at(self, x_m: float, y_m: float) -> Surface:
        if self.kind == "uniform":
            return self.a
        if self.kind == "split":
            return self.a if y_m >= 0.0 else self.b
        return self.a if x_m < self.at_m else self.b

    @property
    def surfaces(self) -> tuple[Surface, ...]:
        return (self.a,) if self.kind == "uniform" else (self.a, self.b)

    @property
    def mu_peak_high(self) -> float:
        """k_H: the higher peak friction of the road's surfaces."""
        return max(s.mu_peak for s in self.surfaces)

    @property
    def mu_peak_low(self) -> float:
        """k_L: the lower peak friction of the road's surfaces."""
        return min(s.mu_peak for s in self.surfaces)

    @property
    def mu_peak(self) -> float:
        """k of the road: uniform: its surface; split or transition: the lower one (k_L)."""
        return self.mu_peak_low

    @property
    def lambda_peak(self) -> float:
        """Slip at the peak of the surface that defines ``mu_peak``."""
        return min(self.surfaces, key=lambda s: s.mu_peak).lambda_peak


def road_from_spec(spec: Mapping[str, Any]) -> Road:
    """Build a Road from the scenario ``road`` mapping (exactly one of the three forms)."""
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise RoadError(
            "road must have exactly one of 'surface', 'split', 'transition'; got "
            f"{sorted(spec) if isinstance(spec, Mapping) else spec!r}"
        )
    ((key, value),) = spec.items()
    if key == "surface":
        s = surface(value)
        return Road("uniform", s, s)
    if key == "split":
        _keys(value, "road.split", ("left", "right"))
        return Road("split", surface(value["left"]), surface(value["right"]))
    if key == "transition":
        _keys(value, "road.transition", ("first", "second", "at_m"))
        at = value["at_m"]
        if (
            isinstance(at, bool)
            or not isinstance(at, int | float)
            or not math.isfinite(at)
            or at < 0
        ):
            raise RoadError(f"road.transition.at_m must be a finite number >= 0, got {at!r}")
        return Road("transition", surface(value["first"]), surface(value["second"]), float(at))
    raise RoadError(f"unknown road key {key!r}; expected 'surface', 'split' or 'transition'")


def _keys(value: Any, where: str, expected: tuple[str, ...]) -> None:
    if not isinstance(value, Mapping) or set(value) != set(expected):
        got = sorted(value) if isinstance(value, Mapping) else value
        raise RoadError(f"{where} must have exactly the keys {list(expected)}, got {got!r}")
