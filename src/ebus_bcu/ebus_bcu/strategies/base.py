"""The strategy interface: what a strategy unit reads, what it commands, what it remembers.

Sign conventions (for every strategy and stage of the BCU step): wheel order fl, fr, rl, rr;
wheel brake torque positive = braking; motor shaft torque positive = driving, negative =
regenerative braking; slip positive in braking; pressures gauge. The motor acts on the rear
wheels through an open differential: a shaft torque T gives -T i / 2 of braking torque at each
rear wheel (i = ``driveline_ratio``), see `rear_wheel_torque_nm` and `shaft_torque_nm`.

A strategy is one object with a ``name`` and a ``command`` method (`Strategy`); the registry
(``ebus_bcu.strategies``) maps the name to it. It gets the cycle's `Estimate` and `Supervision`,
the raw inputs, the control memory of the previous cycle and the parameters, and returns the new
memory and a `Command`: per wheel a pneumatic torque target or a direct valve command, and the
motor shaft torque request. The actuation stage (``ebus_bcu.stages.actuate``) turns that into
valve states. The memory is one record shared by all strategies (a fault switches the strategy
in effect mid-stop, and the next one starts from what the last one left), each unit updates the
fields it owns and passes the others through.

No runtime import of ``ebus_bcu.params`` here or in any strategy module (annotations only), so
params.py can import the registry's names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

# the wheel tuples and indices, re-exported: every strategy module takes them from here
from ebus_bcu.records import B4, F4, FRONT, I4, N_WHEELS, REAR  # noqa: F401

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision

PRESSURE_REACHED_PA = 10e3  # a pressure within this of the foot valve counts as "at supply"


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


# --- helpers every strategy may use (each formula once) ----------------------------------------
def lowpass(prev: float, value: float, tau_s: float, dt_s: float) -> float:
    """First-order low-pass, backward Euler (tau 0: the value itself)."""
    if tau_s <= 0.0:
        return value
    return prev + dt_s / (tau_s + dt_s) * (value - prev)


def ramp(prev: float, target: float, rate: float, dt_s: float) -> float:
    """Move from ``prev`` towards ``target`` by at most ``rate * dt_s``."""
    d = rate * dt_s
    return min(prev + d, max(prev - d, target))


def clip(x: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, x))


def decel_entry_slip(v_ref_mps: float, p: BcuParams) -> float:
    """Slip a wheel needs for the deceleration criterion of ABS entry (phase-plane and
    rule-based): ``abs_entry_min_slip``, and at least ``abs_entry_min_deficit_mps`` of speed
    below the reference. The wheel-speed noise is a speed, so its slip grows as 1 / v: at
    3 m/s the sensors' noise alone reached 0.06 slip, and the differentiated speed's noise the
    decel margin, so a normal stop entered ABS below 6 m/s without the speed floor."""
    return max(
        p.abs_entry_min_slip, p.abs_entry_min_deficit_mps / max(v_ref_mps, p.slip_speed_eps_mps)
    )


def mean_t_dyna_nm(wheels: Sequence[int], est: Estimate) -> float:
    """The common part of ``wheels``' T_dyna: what the motor can give all of them alike."""
    return sum(est.t_dyna_nm[i] for i in wheels) / len(wheels)


def rear_wheel_torque_nm(shaft_nm: float, p: BcuParams) -> float:
    """Braking torque at each rear wheel (+ brakes) from a motor shaft torque (+ drives)."""
    return -shaft_nm * p.driveline_ratio / 2.0


def shaft_torque_nm(rear_wheel_nm: float, p: BcuParams) -> float:
    """Motor shaft torque (+ drives) that gives ``rear_wheel_nm`` braking at each rear wheel."""
    return -2.0 * rear_wheel_nm / p.driveline_ratio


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
