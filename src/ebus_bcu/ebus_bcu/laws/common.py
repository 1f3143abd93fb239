"""The small formulas the laws, the strategies and the stages of the BCU step share, each once.

A leaf below the laws (no import of ebus_bcu at run time; ``BcuParams`` for annotations only).
Signs as in records.py: wheel brake torque positive = braking, motor shaft torque positive =
driving. The motor acts on the rear wheels through an open differential: a shaft torque T gives
-T i / 2 of braking torque at each rear wheel (i = ``driveline_ratio``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams

PRESSURE_REACHED_PA = 10e3  # a pressure within this of the foot valve counts as "at supply"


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


def rear_wheel_torque_nm(shaft_nm: float, p: BcuParams) -> float:
    """Braking torque at each rear wheel (+ brakes) from a motor shaft torque (+ drives)."""
    return -shaft_nm * p.driveline_ratio / 2.0


def shaft_torque_nm(rear_wheel_nm: float, p: BcuParams) -> float:
    """Motor shaft torque (+ drives) that gives ``rear_wheel_nm`` braking at each rear wheel."""
    return -2.0 * rear_wheel_nm / p.driveline_ratio
