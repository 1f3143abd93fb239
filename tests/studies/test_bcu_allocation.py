"""Torque allocation: the MCU's reported envelope holds at every step; no windup in saturation."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ebus_bcu.bcu import initial_state, step
from ebus_bcu.design_model import BusConfig, simulate_stop
from ebus_bcu.params import load_bcu_params
from ebus_bcu.records import BcuInputs

R = 0.48


def envelope(inp: BcuInputs) -> tuple[float, float]:
    """What the BCU may request this cycle: regen within VCU allowance and MCU availability."""
    if not inp.mcu_valid:
        return 0.0, 0.0
    regen = min(inp.regen_allowance_nm, inp.mcu_avail_regen_nm) if inp.regen_enable else 0.0
    return -regen, inp.mcu_avail_drive_nm


@pytest.mark.parametrize("strategy", ["proposed", "proposed_plus", "regen_only", "friction_only"])
@pytest.mark.parametrize("surface", ["dry_asphalt", "snow"])
def test_request_within_reported_envelope_every_step(strategy: str, surface: str) -> None:
    p = load_bcu_params(overrides={"strategy": strategy})
    # a weak motor (400 N m) so the envelope binds during ABS
    tr = simulate_stop(p, BusConfig(surface=surface, motor_max_torque_nm=400.0), 55 / 3.6)
    at_bound = 0
    for inp, o in zip(tr.inputs, tr.outputs, strict=True):
        lo, hi = envelope(inp)
        assert lo - 1e-9 <= o.motor_torque_request_nm <= hi + 1e-9
        at_bound += o.motor_torque_request_nm in (lo, hi) and o.motor_torque_request_nm != 0.0
    if strategy != "friction_only":
        assert at_bound > 5  # the envelope did bind: the check above was exercised


def synthetic(t: float, v: float, rear_slip: float, drive_nm: float, regen_nm: float) -> BcuInputs:
    w = v / R
    return BcuInputs(
        t_s=t,
        wheel_speed_rad_s=(0.95 * w, 0.95 * w, (1 - rear_slip) * w, (1 - rear_slip) * w),
        chamber_pressure_pa=(400e3, 400e3, 300e3, 300e3),
        foot_valve_pressure_pa=800e3,
        accel_x_mps2=-4.0,
        yaw_rate_rad_s=0.0,
        pedal_travel=1.0,
        demand_decel_mps2=8.0,
        vehicle_mode=1,
        vcu_demand_valid=True,
        regen_allowance_nm=2500.0,
        regen_enable=True,
        regen_allowance_valid=True,
        mcu_actual_torque_nm=0.0,
        mcu_motor_speed_rad_s=6.2 * w,
        mcu_avail_regen_nm=regen_nm,
        mcu_avail_drive_nm=drive_nm,
        mcu_fault_flags=0,
        mcu_valid=True,
    )


@pytest.mark.parametrize("strategy", ["proposed", "proposed_plus", "regen_only"])
def test_no_windup_when_the_motor_saturates(strategy: str) -> None:
    """1.5 s with the rear wheels deep in slip and the motor pinned at its limit (its small
    drive limit; regen_only and proposed_plus never drive: 0 N m), then the slip falls below lambda*: the request
    must leave the limit at once."""
    p = replace(load_bcu_params(), strategy=strategy)
    s = initial_state(p)
    t, v = 0.0, 14.0
    hi = 300.0
    limit = 0.0 if strategy in ("regen_only", "proposed_plus") else hi  # these never drive
    outs = []
    for _ in range(150):
        s, o = step(s, synthetic(t, v, 0.4, hi, 2500.0), p)
        outs.append(o)
        t += p.cycle_s
        v -= 4.0 * p.cycle_s
    assert any(o.abs_active[2] for o in outs)
    assert sum(o.motor_torque_request_nm == limit for o in outs[-100:]) > 90  # saturated
    if strategy == "regen_only":
        # the integral did not grow while the output was pinned (conditional integration):
        # 1.5 s of error 0.28 would otherwise have wound it up to ki * 0.42 = 10500 N m
        assert abs(p.pid_ki_nm_per_s * s.control.pid_integral) < 2 * hi
    after = []
    for _ in range(20):
        s, o = step(s, synthetic(t, v, 0.03, hi, 2500.0), p)
        after.append(o.motor_torque_request_nm)
        t += p.cycle_s
        v -= 4.0 * p.cycle_s
    k = next(i for i, x in enumerate(after) if x < limit - 1.0)
    assert k <= 2, f"request stayed at the limit {k} cycles after the slip dropped"
    assert min(after) < 0.0  # and it turns to regen (braking) as the slip is now low
