"""Driver model hosted by the plant: a brake pedal ramp and an optional lane-keeping steer.

The scenario ``driver`` mapping: brake_at_s, pedal (0..1), pedal_rise_s, steering (none |
lane_keep). The pedal is 0 before brake_at_s, rises linearly to ``pedal`` over pedal_rise_s
(a step if 0), and stays there.

lane_keep: a preview (pure-pursuit) driver with a reaction delay, parameters ``driver.*`` of
the plant (every value assumed, see the parameter files):

- what the driver sees: the lateral offset of the point the bus will reach after the preview
  distance L_p = max(v T_p, L_min), e = y + L_p sin(psi) (road frame, target line y = 0,
  heading 0), and the yaw rate r;
- what the driver does, ``reaction_s`` later: the road-wheel angle
  delta = -k_lat atan(2 L e / L_p^2) - k_r r, the pure-pursuit angle for that offset (k_lat 1:
  the geometric angle itself) damped by the yaw rate;
- the steering system limits the road-wheel angle (``steer_max_rad``) and its rate
  (``steer_rate_max_rad_s``, in the plant's steering model), so the driver cannot turn the
  wheel faster than a person does; the hand-wheel angle is ``steering_ratio`` times the
  road-wheel angle (what UN R13 Annex 13 5.3.7 limits).

The delay makes the driver a stateful object: it remembers what it saw (one entry per plant
step, kept for ``reaction_s``). A run makes its own Driver. What the driver does each step is
``cycle.driver_command`` (the plant's cycle runs it, compiled or not); ``Driver.command`` runs
the same function for one step, on its own memory.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

from . import cycle
from .params import PlantParams
from .state import PlantState

STEERING_MODES = ("none", "lane_keep")
#: Values of keys a spec leaves out: no pedal, no steering (the scenario schema decides which
#: keys a scenario must give; the driver model itself only needs a consistent default).
DEFAULTS: dict[str, Any] = {
    "brake_at_s": 0.0,
    "pedal": 0.0,
    "pedal_rise_s": 0.0,
    "steering": "none",
}


class DriverError(ValueError):
    """A driver spec is malformed (the message names the key)."""


class DriverCommand(NamedTuple):
    """What the driver does now (a NamedTuple: asked for at every plant step)."""

    pedal: float  # 0..1
    steer_rad: float  # road-wheel angle demand, + left


def _num(spec: Mapping[str, Any], key: str, lo: float, hi: float) -> float:
    v = spec.get(key, DEFAULTS[key])
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise DriverError(f"driver.{key} must be a finite number, got {v!r}")
    if not lo <= v <= hi:
        raise DriverError(f"driver.{key} = {v!r} is out of range [{lo}, {hi}]")
    return float(v)


class Driver:
    """Driver(spec) -> command(t_s, state, params), called in time order (module docstring)."""

    def __init__(self, spec: Mapping[str, Any]) -> None:
        if not isinstance(spec, Mapping):
            raise DriverError(f"driver must be a mapping, got {spec!r}")
        unknown = sorted(set(spec) - {"brake_at_s", "pedal", "pedal_rise_s", "steering"})
        if unknown:
            raise DriverError(f"unknown driver key(s): {', '.join(unknown)}")
        self.brake_at_s = _num(spec, "brake_at_s", 0.0, 1.0e4)
        self.pedal = _num(spec, "pedal", 0.0, 1.0)
        self.lane_keep = False
        self.pedal_rise_s = _num(spec, "pedal_rise_s", 0.0, 100.0)
        self.steering = spec.get("steering", DEFAULTS["steering"])
        if self.steering not in STEERING_MODES:
            raise DriverError(
                f"driver.steering must be one of {list(STEERING_MODES)}, got {self.steering!r}"
            )
        self.lane_keep = self.steering == "lane_keep"
        self._seen: list[float] = []  # Driver.command's sights (cycle.driver_command)
        self._seen_at = [0, 0]

    def row(self, params: PlantParams) -> list[float]:
        """This driver with the plant's ``driver.*`` parameters, as ``cycle.driver_command``
        reads it (``cycle.DRIVER_FIELDS``)."""
        p = params
        values = {
            "brake_at_s": self.brake_at_s,
            "pedal": self.pedal,
            "pedal_rise_s": self.pedal_rise_s,
            "lane_keep": 1.0 if self.lane_keep else 0.0,
            "preview_time_s": p.driver_preview_time_s,
            "preview_min_m": p.driver_preview_min_m,
            "reaction_s": p.driver_reaction_s,
            "lateral_gain": p.driver_lateral_gain,
            "wheelbase_m": p.vehicle_wheelbase_m,
            "yaw_rate_gain_s": p.driver_yaw_rate_gain_s,
            "steer_max_rad": p.driver_steer_max_rad,
        }
        return [values[name] for name in cycle.DRIVER_FIELDS]

    @staticmethod
    def sights_kept(params: PlantParams, dt_s: float) -> int:
        """How many sights the driver holds at most when asked every ``dt_s``: those within the
        reaction time, one a step, and two more (the buffer ``cycle.driver_command`` fills)."""
        return int(params.driver_reaction_s / dt_s) + 8

    def command(self, t_s: float, state: PlantState, params: PlantParams) -> DriverCommand:
        """Pedal travel and road-wheel steer demand now (called in time order)."""
        seen, at = self._seen, self._seen_at
        first, count = at
        if count == len(seen) // cycle.SIGHT:  # the ring is full: more room, the sights in order
            k = cycle.SIGHT
            kept = [seen[k * ((first + i) % count) + j] for i in range(count) for j in range(k)]
            self._seen = seen = kept + [0.0] * (k * max(count, 8))
            at[0] = 0
        pedal, steer = cycle.driver_command(
            t_s,
            state.vx_mps,
            state.y_m,
            state.yaw_rad,
            state.yaw_rate_rad_s,
            self.row(params),
            seen,
            at,
        )
        return DriverCommand(pedal, steer)
