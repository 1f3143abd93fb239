"""The strategy interface: what a strategy unit reads, what it commands, what it remembers.

Sign conventions (for every strategy and stage of the BCU step): wheel order fl, fr, rl, rr;
wheel brake torque positive = braking; motor shaft torque positive = driving, negative =
regenerative braking; slip positive in braking; pressures gauge. The motor acts on the rear
wheels through an open differential: a shaft torque T gives -T i / 2 of braking torque at each
rear wheel (i = ``driveline_ratio``), see `ebus_bcu.laws.common.rear_wheel_torque_nm`.

A strategy is one object with a ``name`` and a ``command`` method (`Strategy`); the registry
(``ebus_bcu.strategies``) maps the name to it. It gets the cycle's `Estimate` and `Supervision`,
the raw inputs, the control memory of the previous cycle and the parameters, and returns the new
memory and a `Command` (both in ``ebus_bcu.records``): per wheel a pneumatic torque target or a direct valve command, and the
motor shaft torque request. The actuation stage (``ebus_bcu.stages.actuate``) turns that into
valve states. The memory (`ControlMemory`) is one record shared by all strategies (a fault switches the strategy
in effect mid-stop, and the next one starts from what the last one left), each unit updates the
fields it owns and passes the others through. The laws a strategy applies (phase plane,
rule-based ABS, axle regulation) are functions in ``ebus_bcu.laws``.

Each unit is written once, as row code in numba's subset of Python (ebus_msgs_py.kernels): a
function ``<unit>_row(y, at, est, sup, u, p, cmd)`` on the `ControlMemory` row at offset ``at``
of ``y`` (read and updated in place), the `Estimate`, `Supervision` and `BcuInputs` rows (``E_*``,
``SUP_*``, ``U_*`` of ebus_bcu.rows) and the `Command` row ``cmd`` it writes (``CMD_*``; NaN for
a None wheel); `ebus_bcu.strategies.strategy_row` dispatches on the strategy's DBC code. The
unit's ``command`` runs its row function interpreted on the records (`command_on_rows`). ``p``
is anything with `BcuParams`' attributes (the parameters, or a kernel's view of them).

No runtime import of ``ebus_bcu.params`` here or in any strategy module (annotations only; the
rows' parameters' view imports it only when one is built), so params.py can import the
registry's names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from ebus_bcu import rows
from ebus_bcu.laws.common import ramp, shaft_torque_nm
from ebus_bcu.records import REAR, Command, ControlMemory
from ebus_bcu.rows import (
    COMMAND_SIZE,
    E_BRAKING,
    E_DEMAND,
    E_MASS,
    E_T_DYNA,
    NONE,
    SUP_SHAFT_MIN,
    U_DEMAND_DECEL,
    U_VCU_DEMAND_VALID,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate, Supervision


@runtime_checkable
class Strategy(Protocol):
    """One ABS / torque allocation strategy, selectable by ``name``."""

    name: str

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        """One cycle: the new memory and the wheel and motor commands."""
        ...


def command_on_rows(
    row: Callable[..., None],
    est: Estimate,
    sup: Supervision,
    inputs: BcuInputs,
    memory: ControlMemory,
    p: BcuParams,
) -> tuple[ControlMemory, Command]:
    """A unit's ``command``: its row function ``row`` (module docstring) run interpreted on the
    records' rows; the new memory and the command as records. ``p`` is passed as it is (not a
    view): what the row code reads of it is what it reads (tests/unit/test_sweep_reads.py)."""
    y = rows.to_row(memory)
    cmd = [NONE] * COMMAND_SIZE
    row(y, 0, rows.to_row(est), rows.to_row(sup), rows.to_row(inputs), p, cmd)
    return rows.from_row(ControlMemory, y), rows.from_row(Command, cmd)


# --- helpers the strategies share (the laws': ebus_bcu.laws.common) ----------------------------
def mean_t_dyna_nm(wheels: Sequence[int], est: Any) -> float:
    """The common part of ``wheels``' T_dyna (the `Estimate` row ``est``): what the motor can
    give all of them alike."""
    total = 0.0  # (a sum from zero, as Python's sum: -0.0 + -0.0 gives 0.0 here too)
    for i in wheels:
        total += est[E_T_DYNA + i]
    return total / len(wheels)


def series_blend_wheel_nm(est: Any, sup: Any, u: Any, p: BcuParams) -> float:
    """Per rear wheel regen share of series blending (braking positive): the motor brakes the
    rear axle first, up to the regen it may request, never more than the rear driver demand
    (and the VCU's demanded deceleration, when valid). The `Estimate`, `Supervision` and
    `BcuInputs` rows."""
    rear_demand = est[E_DEMAND + REAR[0]] + est[E_DEMAND + REAR[1]]
    if u[U_VCU_DEMAND_VALID] != 0.0:
        rear_demand = min(rear_demand, est[E_MASS] * u[U_DEMAND_DECEL] * p.wheel_radius_m)
    axle = min(rear_demand, -sup[SUP_SHAFT_MIN] * p.driveline_ratio)
    return max(axle, 0.0) / 2.0


def series_blend_ramp_nm(prev_nm: float, est: Any, sup: Any, u: Any, p: BcuParams) -> float:
    """The shaft request ramped from last cycle's (regen side only) towards series blending
    (towards 0 when the driver does not brake); the caller clips it to [shaft_min_nm, 0]."""
    want = 0.0
    if est[E_BRAKING] != 0.0:
        want = shaft_torque_nm(series_blend_wheel_nm(est, sup, u, p), p)
    return ramp(min(prev_nm, 0.0), want, p.regen_ramp_nm_per_s, p.cycle_s)
