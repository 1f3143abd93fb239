"""ABS entry on the deceleration criterion needs a speed deficit as well as a slip
(`ebus_bcu.laws.common.decel_entry_slip`): the wheel-speed sensors' noise is a speed, so
at low speed its slip alone met the 0.05 of ``abs_entry_min_slip``, and the differentiated
speed's noise the deceleration margin, and a normal stop entered ABS below 6 m/s."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ebus_bcu.laws.common import decel_entry_slip
from ebus_bcu.laws.phase_plane_abs import phase_plane_wheels
from ebus_bcu.laws.rule_based import RB_HOLD, RB_NORMAL, RB_RELEASE, rule_based_abs
from ebus_bcu.params import load_bcu_params
from ebus_bcu.records import ControlMemory
from helpers.bcu_records import estimate

P = load_bcu_params(overrides={"strategy": "proposed"})


def test_the_decel_criterion_needs_the_larger_of_the_slip_and_the_speed_floor() -> None:
    floor = P.abs_entry_min_deficit_mps
    assert floor > 0.0
    fast = 2.0 * floor / P.abs_entry_min_slip  # well above where the floor bites
    assert decel_entry_slip(fast, P) == P.abs_entry_min_slip
    assert decel_entry_slip(3.0, P) == pytest.approx(floor / 3.0)
    # near standstill the slip's own denominator floor applies
    assert decel_entry_slip(0.0, P) == pytest.approx(floor / P.slip_speed_eps_mps)


def _wheel_decelerating(v_ref_mps: float, slip: float):
    """Every wheel at ``slip``, decelerating 6 m/s^2 beyond the body (past the 4 m/s^2 margin)."""
    e = estimate(slip=slip)
    return replace(e, v_ref_mps=v_ref_mps, wheel_accel_mps2=(e.accel_x_mps2 - 6.0,) * 4)


@pytest.mark.parametrize(
    ("v_ref_mps", "slip", "enters"),
    [
        (3.0, 0.06, False),  # 0.18 m/s of deficit: within the sensors' noise
        (3.0, 0.12, True),  # 0.36 m/s, and above abs_entry_slip anyway
        (3.0, 0.09, False),  # 0.27 m/s: below the 0.3 m/s floor
        (12.0, 0.06, True),  # 0.72 m/s: the floor does not bite at speed
        (12.0, 0.04, False),  # below abs_entry_min_slip, as before
    ],
)
def test_phase_plane_entry(v_ref_mps: float, slip: float, enters: bool) -> None:
    m = phase_plane_wheels(
        range(4), _wheel_decelerating(v_ref_mps, slip), ControlMemory(), False, P
    )
    assert m.abs_active == (enters,) * 4


def test_rule_based_entry_uses_the_same_floor() -> None:
    def phase(v_ref_mps: float, slip: float) -> int:
        e = _wheel_decelerating(v_ref_mps, slip)
        decel = decel_entry_slip(v_ref_mps, P)
        args = (0.0, slip, e.wheel_accel_mps2[0], e.accel_x_mps2, 2e5, 2e5, True, P, decel)
        return rule_based_abs(RB_NORMAL, *args)[0]

    assert phase(3.0, 0.06) == RB_NORMAL  # noise at low speed: no hold
    assert phase(12.0, 0.06) == RB_HOLD  # at speed: -a with slip holds pressure, as before
    assert phase(3.0, 0.25) == RB_RELEASE  # deep slip releases at any speed
