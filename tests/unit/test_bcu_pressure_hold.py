"""The pressure controller's preference for hold (issue 26 item 1): under anti-lock control a
pulse fires only once the error is ``valve_*_error_ratio`` times its one-pulse step (1: never
past the target), where the nearest-state rule (0.5) fired pulses that overshot by up to half a
step.

Pure-law tests on `ebus_bcu.pressure`, against its own chamber calibration, no plant."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ebus_bcu.params import load_bcu_params
from ebus_bcu.pressure import (
    VALVE_EXHAUST,
    VALVE_HOLD,
    VALVE_INFLATE,
    min_pulse_s,
    predicted_pressure_pa,
    valve_for_target,
)
from ebus_bcu.records import ValveState

SHIPPED = replace(load_bcu_params(overrides={"strategy": "proposed"}), valve_latency_s=0.0)
P = replace(SHIPPED, valve_hold_relax_s=0.0)  # the band alone (its relaxing: the last test)
SUPPLY_PA = 800e3
AT_PA = 400e3  # a chamber mid-way, as in wet-road ABS


def settled(cmd: int, held_s: float = 1.0) -> ValveState:
    """A valve that has kept ``cmd`` for ``held_s``, past its minimum pulse (free to change)."""
    return ValveState(cmd, held_s, (cmd,))


def step_pa(cmd: int, prev: int) -> float:
    """The step one minimum pulse of ``cmd`` makes from AT_PA (the controller's own model)."""
    after = predicted_pressure_pa(cmd, AT_PA, SUPPLY_PA, prev, P, min_pulse_s(P))
    return abs(after - AT_PA)


def test_the_shipped_ratios_prefer_hold_to_the_nearest_state():
    # inflate never past the target; exhaust later than the nearest state
    assert SHIPPED.valve_inflate_error_ratio >= 1.0 and SHIPPED.valve_exhaust_error_ratio > 0.5
    assert SHIPPED.valve_hold_relax_s > 0.0
    assert P.pressure_deadband_pa < step_pa(VALVE_INFLATE, VALVE_HOLD)  # the band is the step


@pytest.mark.parametrize(("cmd", "sign"), [(VALVE_INFLATE, 1.0), (VALVE_EXHAUST, -1.0)])
def test_an_error_below_its_ratio_of_one_pulse_step_holds_a_larger_one_pulses(cmd, sign):
    step = step_pa(cmd, VALVE_HOLD)
    assert step > 10e3  # a real step, well above the deadband (25-60 kPa here)
    ratio = P.valve_inflate_error_ratio if cmd == VALVE_INFLATE else P.valve_exhaust_error_ratio
    near = AT_PA + sign * 0.6 * step  # the nearest-state rule pulses here (0.6 > 0.5)
    far = AT_PA + sign * (ratio + 0.05) * step
    assert valve_for_target(settled(VALVE_HOLD), near, AT_PA, SUPPLY_PA, P).cmd == VALVE_HOLD
    assert valve_for_target(settled(VALVE_HOLD), far, AT_PA, SUPPLY_PA, P).cmd == cmd
    nearest = replace(P, valve_inflate_error_ratio=0.5, valve_exhaust_error_ratio=0.5)
    assert valve_for_target(settled(VALVE_HOLD), near, AT_PA, SUPPLY_PA, nearest).cmd == cmd
    # outside anti-lock control the nearest state, whatever the ratios
    out = valve_for_target(settled(VALVE_HOLD), near, AT_PA, SUPPLY_PA, P, prefer_hold=False)
    assert out.cmd == cmd


def test_the_chamber_approaches_a_target_from_below_without_passing_it():
    """A target 2.6 steps above the chamber: the shipped rule inflates twice and holds about
    0.6 steps short of it (within its band); the nearest-state rule pulses a third time and
    ends about 0.4 steps past it, air that the next release vents again."""

    def run(params) -> float:
        vs, x = settled(VALVE_HOLD), AT_PA
        for _ in range(10):
            vs = valve_for_target(vs, target, x, SUPPLY_PA, params)
            x = predicted_pressure_pa(vs.cmd, x, SUPPLY_PA, VALVE_HOLD, params, params.cycle_s)
        return x

    target = AT_PA + 2.6 * step_pa(VALVE_INFLATE, VALVE_HOLD)
    step = step_pa(VALVE_INFLATE, VALVE_HOLD)
    assert target - P.valve_inflate_error_ratio * step < run(P) <= target
    nearest = replace(P, valve_inflate_error_ratio=0.5, valve_exhaust_error_ratio=0.5)
    assert run(nearest) > target


def test_a_long_hold_relaxes_to_the_nearest_state():
    """A chamber 0.8 inflate steps under its target (inside the band): held at first, it takes
    the nearest state once the hold has lasted ``valve_hold_relax_s`` (no lasting offset: a
    front wheel under ABS was held 40 kPa under its target for 2.4 s without it)."""
    step = step_pa(VALVE_INFLATE, VALVE_HOLD)
    target = AT_PA + 0.8 * step
    relax = SHIPPED.valve_hold_relax_s
    fresh = settled(VALVE_HOLD, SHIPPED.cycle_s)
    assert valve_for_target(fresh, target, AT_PA, SUPPLY_PA, SHIPPED).cmd == VALVE_HOLD
    old = settled(VALVE_HOLD, relax)
    assert valve_for_target(old, target, AT_PA, SUPPLY_PA, SHIPPED).cmd == VALVE_INFLATE
    # without the relaxing, the band holds for good
    assert valve_for_target(old, target, AT_PA, SUPPLY_PA, P).cmd == VALVE_HOLD


def test_at_a_low_target_the_band_is_a_share_of_it_but_never_below_the_nearest_state():
    """Snow and ice targets: one pulse's step hardly shrinks at a low chamber pressure (the
    fill is choked), so a band of 1.5 steps would be a large share of the brake torque. It is
    at most ``valve_hold_max_error_share`` of the target, and never narrower than the nearest
    state's half step."""
    share = P.valve_hold_max_error_share
    assert 0.0 < share < 1.0
    low = 100e3
    after = predicted_pressure_pa(VALVE_INFLATE, low, SUPPLY_PA, VALVE_HOLD, P, min_pulse_s(P))
    step = after - low
    assert step > 0.5 * step_pa(VALVE_INFLATE, VALVE_HOLD)  # choked: about the step at 4 bar
    # an error between the capped band and the ratio's band: inflates, where 1.5 steps held
    target = low + 0.9 * step
    assert share * target < 0.9 * step < P.valve_inflate_error_ratio * step
    assert valve_for_target(settled(VALVE_HOLD), target, low, SUPPLY_PA, P).cmd == VALVE_INFLATE
    wide = replace(P, valve_hold_max_error_share=10.0)  # no cap: the band of steps
    assert valve_for_target(settled(VALVE_HOLD), target, low, SUPPLY_PA, wide).cmd == VALVE_HOLD
    # near zero the cap would be below half a step: the nearest state's rule holds instead
    tiny = 0.0
    step0 = predicted_pressure_pa(VALVE_INFLATE, tiny, SUPPLY_PA, VALVE_HOLD, P, min_pulse_s(P))
    assert share * 0.45 * step0 < 0.5 * step0
    assert valve_for_target(settled(VALVE_HOLD), 0.45 * step0, tiny, SUPPLY_PA, P).cmd == VALVE_HOLD
    assert (
        valve_for_target(settled(VALVE_HOLD), 0.55 * step0, tiny, SUPPLY_PA, P).cmd == VALVE_INFLATE
    )
