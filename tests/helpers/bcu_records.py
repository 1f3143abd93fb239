"""The BCU's own records (Estimate, Supervision, ControlMemory) as the pure-law tests build
them: a braking bus at 10 m/s with ABS on every wheel (tests/unit/test_bcu_regen_share.py,
tests/unit/test_bcu_unseen_wheel.py), and one sensor's plausibility check on its record."""

from __future__ import annotations

from ebus_bcu import rows
from ebus_bcu.laws import estimation as est
from ebus_bcu.records import ControlMemory, Estimate, SensorHealth, Supervision

REAR_ABS = [2, 3]


def estimate(t_dyna=(0.0, 0.0, 0.0, 0.0), slip=0.1) -> Estimate:
    return Estimate(
        v_ref_mps=10.0,
        accel_x_mps2=-5.0,
        mass_kg=18000.0,
        excluded=(False,) * 4,
        axle_dead=(False,) * 4,
        slip=(slip,) * 4,
        wheel_accel_mps2=(-5.0,) * 4,
        t_steady_nm=(9000.0, 9000.0, 7000.0, 7000.0),
        t_dyna_nm=t_dyna,
        demand_nm=(20000.0,) * 4,
        pneumatic_nm=(0.0,) * 4,
        foot_valve_pressure_pa=800e3,
        braking=True,
        abs_allowed=True,
    )


def supervision(shaft_min_nm: float) -> Supervision:
    return Supervision(False, False, False, "proposed_plus", shaft_min_nm, 500.0)


def memory(steady_rl: float, steady_rr: float) -> ControlMemory:
    return ControlMemory(
        abs_active=(True, True, True, True),
        t_steady_filt_nm=(9000.0, 9000.0, steady_rl, steady_rr),
    )


def check_sensor(h: SensorHealth, *args, **kwargs) -> SensorHealth:
    """`ebus_bcu.laws.estimation.check_sensor` on a `SensorHealth` record (it updates a flat
    row): the record after one cycle; ``args`` and ``kwargs`` as the law takes them after
    ``out``."""
    row = rows.to_row(h)
    out = [0.0] * len(row)
    est.check_sensor(row, 0, out, *args, **kwargs)
    return rows.from_row(SensorHealth, out)
