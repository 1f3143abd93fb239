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
step, kept for ``reaction_s``). A run makes its own Driver.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any, NamedTuple

from .params import PlantParams
from .plant import PlantState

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
        self._seen: deque[tuple[float, float, float, float]] = deque()  # (t, e, L_p, yaw rate)

    def pedal_at(self, t_s: float) -> float:
        if t_s < self.brake_at_s:
            return 0.0
        if self.pedal_rise_s <= 0.0:
            return self.pedal
        frac = (t_s - self.brake_at_s) / self.pedal_rise_s
        return self.pedal * (frac if frac < 1.0 else 1.0)

    def command(self, t_s: float, state: PlantState, params: PlantParams) -> DriverCommand:
        """Pedal travel and road-wheel steer demand now (called every plant step, in time
        order: no min/max on the hot path)."""
        pedal = self.pedal_at(t_s)
        if not self.lane_keep:
            return DriverCommand(pedal, 0.0)
        lp = abs(state.vx_mps) * params.driver_preview_time_s
        if lp < params.driver_preview_min_m:
            lp = params.driver_preview_min_m
        e = state.y_m + lp * math.sin(state.yaw_rad)
        seen = self._seen
        seen.append((t_s, e, lp, state.yaw_rate_rad_s))
        # act on the latest sight at least reaction_s old (the oldest one until there is one)
        due = t_s - params.driver_reaction_s + 1e-12
        while len(seen) > 1 and seen[1][0] <= due:
            seen.popleft()
        _, e, lp, yaw_rate = seen[0]
        delta = -params.driver_lateral_gain * math.atan(
            2.0 * params.vehicle_wheelbase_m * e / (lp * lp)
        )
        delta -= params.driver_yaw_rate_gain_s * yaw_rate
        smax = params.driver_steer_max_rad
        return DriverCommand(pedal, smax if delta > smax else (-smax if delta < -smax else delta))
