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
from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.records import FRONT, REAR, ControlMemory
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_GMA,
    CMD_TORQUE_TARGET,
    CMD_VALVE_OVERRIDE,
    E_DEMAND,
    E_EXCLUDED,
    E_PNEUMATIC,
    ESTIMATE_SIZE,
    NONE,
)
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import B4


def gma_allowance_row(y: Any, at: int, est: Any, p: BcuParams) -> tuple[float, float]:
    """(front left/right allowance [N m], the new GMA time [s]) for this cycle's ABS flags (the
    `ControlMemory` row at offset ``at`` of ``y``: its flags and last GMA time; the `Estimate`
    row ``est``: the excluded sensors). None (inf) on an axle with an excluded wheel-speed
    sensor: the actuation already holds that wheel below its partner (stages/actuate.py), and
    holding the partner to it in turn would ratchet both brakes down."""
    if y[at + CM_ABS_ACTIVE + FRONT[0]] == 0.0 and y[at + CM_ABS_ACTIVE + FRONT[1]] == 0.0:
        return math.inf, 0.0
    gma_s = y[at + CM_GMA] + p.cycle_s
    excluded = est[E_EXCLUDED + FRONT[0]] != 0.0 or est[E_EXCLUDED + FRONT[1]] != 0.0
    if p.gma_rate_nm_per_s <= 0.0 or excluded:
        return math.inf, gma_s
    return min(p.gma_initial_nm + p.gma_rate_nm_per_s * gma_s, p.gma_max_nm), gma_s


def rear_allowance_row(y: Any, at: int, est: Any, p: BcuParams) -> float:
    """Rear left/right allowance [N m] this cycle (rows as `gma_allowance_row`): the MIR limit while
    a rear wheel is under ABS, none otherwise (then both follow the driver's demand anyway) and
    none with an excluded rear sensor (as `gma_allowance_row`: measured, a stuck rear sensor on wet
    asphalt took friction_only's stop from 24 m to 37 m)."""
    if est[E_EXCLUDED + REAR[0]] != 0.0 or est[E_EXCLUDED + REAR[1]] != 0.0:
        return math.inf
    if y[at + CM_ABS_ACTIVE + REAR[0]] != 0.0 or y[at + CM_ABS_ACTIVE + REAR[1]] != 0.0:
        return p.rear_split_max_nm
    return math.inf


def _flag_rows(memory: ControlMemory, abs_active: B4, excluded: B4) -> tuple[list, list]:
    """(a `ControlMemory` row: ``memory`` with ``abs_active``, an `Estimate` row holding only
    ``excluded``) for the record forms of the allowances."""
    y = rows.to_row(memory)
    est = [0.0] * ESTIMATE_SIZE
    for i in range(len(abs_active)):
        y[CM_ABS_ACTIVE + i] = 1.0 if abs_active[i] else 0.0
        est[E_EXCLUDED + i] = 1.0 if excluded[i] else 0.0
    return y, est


def gma_allowance_nm(
    memory: ControlMemory, abs_active: B4, excluded: B4, p: BcuParams
) -> tuple[float, float]:
    """`gma_allowance_row` on the records: ``memory``'s GMA time, the flags ``abs_active`` and
    ``excluded``."""
    y, est = _flag_rows(memory, abs_active, excluded)
    return gma_allowance_row(y, 0, est, p)


def rear_allowance_nm(abs_active: B4, excluded: B4, p: BcuParams) -> float:
    """`rear_allowance_row` on the flags ``abs_active`` and ``excluded``."""
    y, est = _flag_rows(ControlMemory(), abs_active, excluded)
    return rear_allowance_row(y, 0, est, p)


def limit_pair(a: float, b: float, allowance_nm: float) -> tuple[float, float]:
    """The two wheels' torques with the higher at most ``allowance_nm`` above the lower."""
    cap = min(a, b) + allowance_nm
    return min(a, cap), min(b, cap)


def cap_rule_based_row(
    i: int,
    j: int,
    allowance_nm: float,
    y: Any,
    at: int,
    est: Any,
    cmd: Any,
    tolerance_ratio: float,
) -> None:
    """Hold the higher wheel of the pair (i, j) to the lower one's measured torque times
    1 + ``tolerance_ratio`` (``axle_brake_tolerance_ratio``: the two brakes' gain spread), plus
    ``allowance_nm`` (rule-based ABS, which commands valves), while the higher wheel is not
    under ABS itself: on split adhesion that is the high-adhesion wheel, whose pressure would
    rise with the driver's; a wheel under its own ABS cycle is governed by it. (Holding each of
    two cycling wheels to the other ratchets both down when the reapply pulses are slow:
    conventional 30 ms solenoids took friction_only's wet stop from 33 m to 57 m.)

    The measured brake torque is the `Estimate` row ``est``'s pneumatic torque (chamber pressure
    times K_b), the ABS flags the `ControlMemory` row at offset ``at`` of ``y``; the `Command` row
    ``cmd`` being built (torque targets, NaN = the driver's demand; valve overrides, NaN = none)
    is changed in place. The higher wheel's own release (exhaust) always goes through, and so
    does a hold below the cap; otherwise its command becomes the torque target min(what it
    wanted, cap): the actuation inflates up to the cap, holds or exhausts.
    """
    if math.isinf(allowance_nm):
        return
    torque_i, torque_j = est[E_PNEUMATIC + i], est[E_PNEUMATIC + j]
    high, low = (i, j) if torque_i >= torque_j else (j, i)
    cap = est[E_PNEUMATIC + low] * (1.0 + tolerance_ratio) + allowance_nm
    override = cmd[CMD_VALVE_OVERRIDE + high]
    if y[at + CM_ABS_ACTIVE + high] != 0.0 or override == VALVE_EXHAUST:
        return
    if override == VALVE_HOLD and est[E_PNEUMATIC + high] <= cap:
        return
    target = cmd[CMD_TORQUE_TARGET + high]
    want = est[E_DEMAND + high] if target != target else target
    if override != override and want <= cap:
        return
    cmd[CMD_VALVE_OVERRIDE + high] = NONE
    cmd[CMD_TORQUE_TARGET + high] = min(want, cap)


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
    """`cap_rule_based_row` on sequences: ``torque_nm`` each wheel's measured brake torque,
    ``demand_nm`` the driver's, ``targets`` (None = the driver's demand) and ``overrides``
    (valve commands, None = none) the command being built, changed in place."""
    y, est = _flag_rows(ControlMemory(), abs_active, (False,) * len(abs_active))
    cmd = [NONE] * rows.COMMAND_SIZE
    for k in range(len(targets)):
        est[E_PNEUMATIC + k], est[E_DEMAND + k] = torque_nm[k], demand_nm[k]
        cmd[CMD_TORQUE_TARGET + k] = NONE if targets[k] is None else targets[k]
        cmd[CMD_VALVE_OVERRIDE + k] = NONE if overrides[k] is None else float(overrides[k])
    cap_rule_based_row(pair[0], pair[1], allowance_nm, y, 0, est, cmd, tolerance_ratio)
    for k in range(len(targets)):
        t, o = cmd[CMD_TORQUE_TARGET + k], cmd[CMD_VALVE_OVERRIDE + k]
        targets[k] = None if t != t else t
        overrides[k] = None if o != o else int(o)
