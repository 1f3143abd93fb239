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

No runtime import of ``ebus_bcu.params`` here or in any strategy module (annotations only), so
params.py can import the registry's names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

from ebus_bcu.laws.common import ramp, shaft_torque_nm

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision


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


# --- helpers the strategies share (the laws': ebus_bcu.laws.common) ----------------------------
def mean_t_dyna_nm(wheels: Sequence[int], est: Estimate) -> float:
    """The common part of ``wheels``' T_dyna: what the motor can give all of them alike."""
    return sum(est.t_dyna_nm[i] for i in wheels) / len(wheels)


def series_blend_wheel_nm(
    est: Estimate, sup: Supervision, inputs: BcuInputs, p: BcuParams
) -> float:
    """Per rear wheel regen share of series blending (braking positive): the motor brakes the
    rear axle first, up to the regen it may request, never more than the rear driver demand
    (and the VCU's demanded deceleration, when valid)."""
    rear_demand = est.demand_nm[2] + est.demand_nm[3]
    if inputs.vcu_demand_valid:
        rear_demand = min(rear_demand, est.mass_kg * inputs.demand_decel_mps2 * p.wheel_radius_m)
    axle = min(rear_demand, -sup.shaft_min_nm * p.driveline_ratio)
    return max(axle, 0.0) / 2.0


def series_blend_ramp_nm(
    prev_nm: float, est: Estimate, sup: Supervision, inputs: BcuInputs, p: BcuParams
) -> float:
    """The shaft request ramped from last cycle's (regen side only) towards series blending
    (towards 0 when the driver does not brake); the caller clips it to [shaft_min_nm, 0]."""
    want = shaft_torque_nm(series_blend_wheel_nm(est, sup, inputs, p), p) if est.braking else 0.0
    return ramp(min(prev_nm, 0.0), want, p.regen_ramp_nm_per_s, p.cycle_s)
