"""Left/right regulation of each axle, shared by every ABS strategy: what a commercial bus ABS
does so that split adhesion does not turn the bus.

- **Front axle, yaw-moment build-up (GMA).** Once a front wheel is under ABS (the low-adhesion
  side's first control cycle), the other front wheel's brake torque may exceed it by an
  allowance that starts at ``gma_initial_nm`` and grows at ``gma_rate_nm_per_s``: the
  high-adhesion wheel's pressure rises at a limited rate, so the yaw moment builds slowly
  enough for the driver to counter-steer. The time counts while any front wheel is under ABS
  (``ControlMemory.gma_s``) and restarts when neither is.
- **Rear axle, modified individual regulation (MIR).** While a rear wheel is under ABS the
  higher rear wheel's brake torque may exceed the lower one's by at most ``rear_split_max_nm``
  (0 = select-low: both rear wheels get the lower one's torque). The rear axle cannot be
  steered against, so its yaw moment is what turns a bus on split adhesion; and the motor acts
  through an open differential on both rear wheels alike, so on this axle the two wheels'
  torques stay close whichever actuator carries them.

Both act on the phase-plane strategies' torque targets (`limit_pair`) and on the rule-based
valve commands (`cap_rule_based`: the higher wheel's measured torque, from its chamber pressure,
is held to the lower wheel's, widened by the brakes' tolerance, plus the allowance while it is
not under ABS itself). On a uniform road the two wheels of an axle brake alike and the limits
do not bind; the tolerance keeps it so for brakes that differ as built: the measured torque is
pressure times the nominal K_b, so the stronger brake's wheel enters ABS first at a pressure its
partner needs a few per cent more than to brake alike.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ebus_bcu.records import FRONT, REAR
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import B4, ControlMemory


def gma_allowance_nm(
    memory: ControlMemory, abs_active: B4, excluded: B4, p: BcuParams
) -> tuple[float, float]:
    """(front left/right allowance [N m], the new GMA time [s]) for this cycle's ABS flags.
    None (inf) on an axle with an excluded wheel-speed sensor: the actuation already holds
    that wheel below its partner (stages/actuate.py), and holding the partner to it in turn
    would ratchet both brakes down."""
    if not (abs_active[FRONT[0]] or abs_active[FRONT[1]]):
        return math.inf, 0.0
    gma_s = memory.gma_s + p.cycle_s
    if p.gma_rate_nm_per_s <= 0.0 or excluded[FRONT[0]] or excluded[FRONT[1]]:
        return math.inf, gma_s
    return min(p.gma_initial_nm + p.gma_rate_nm_per_s * gma_s, p.gma_max_nm), gma_s


def rear_allowance_nm(abs_active: B4, excluded: B4, p: BcuParams) -> float:
    """Rear left/right allowance [N m] this cycle: the MIR limit while a rear wheel is under
    ABS, none otherwise (then both follow the driver's demand anyway) and none with an excluded
    rear sensor (as `gma_allowance_nm`: measured, a stuck rear sensor on wet asphalt took
    friction_only's stop from 24 m to 37 m)."""
    if excluded[REAR[0]] or excluded[REAR[1]]:
        return math.inf
    if abs_active[REAR[0]] or abs_active[REAR[1]]:
        return p.rear_split_max_nm
    return math.inf


def limit_pair(a: float, b: float, allowance_nm: float) -> tuple[float, float]:
    """The two wheels' torques with the higher at most ``allowance_nm`` above the lower."""
    cap = min(a, b) + allowance_nm
    return min(a, cap), min(b, cap)


def cap_rule_based(
    pair: tuple[int, int],
    allowance_nm: float,
    torque_nm: Sequence[float],
    demand_nm: Sequence[float],
    abs_active: B4,
    targets: list[float | None],
    overrides: list[int | None],
    tolerance_ratio: float,
) -> None:
    """Hold the higher wheel of ``pair`` to the lower one's measured torque times
    1 + ``tolerance_ratio`` (``axle_brake_tolerance_ratio``: the two brakes' gain spread), plus
    ``allowance_nm`` (rule-based ABS, which commands valves), while the higher wheel is not
    under ABS itself: on split adhesion that is the high-adhesion wheel, whose pressure would
    rise with the driver's; a wheel under its own ABS cycle is governed by it. (Holding each of
    two cycling wheels to the other ratchets both down when the reapply pulses are slow:
    conventional 30 ms solenoids took friction_only's wet stop from 33 m to 57 m.)

    ``torque_nm`` is each wheel's measured brake torque (chamber pressure times K_b); ``targets``
    (None = the driver's demand, ``demand_nm``) and ``overrides`` (valve commands) are the
    command being built, changed in place. The higher wheel's own release (exhaust) always
    goes through, and so does a hold below the cap; otherwise its command becomes the torque
    target min(what it wanted, cap): the actuation inflates up to the cap, holds or exhausts.
    """
    if math.isinf(allowance_nm):
        return
    i, j = pair
    high, low = (i, j) if torque_nm[i] >= torque_nm[j] else (j, i)
    cap = torque_nm[low] * (1.0 + tolerance_ratio) + allowance_nm
    if abs_active[high] or overrides[high] == VALVE_EXHAUST:
        return
    if overrides[high] == VALVE_HOLD and torque_nm[high] <= cap:
        return
    want = demand_nm[high] if targets[high] is None else targets[high]
    if overrides[high] is None and want <= cap:
        return
    overrides[high], targets[high] = None, min(want, cap)
