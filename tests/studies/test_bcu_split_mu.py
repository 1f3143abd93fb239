"""Left/right regulation of the axles (laws/axle.py: yaw-moment build-up on the front,
modified individual regulation on the rear) on split mu, on the full plant (batch engine: the
graph's numbers): the yaw moment builds slowly enough for the driver, braking stays above R13's
floor, and uniform roads are not worse off."""

from __future__ import annotations

import pytest

from ebus_plant.road import surface
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch
from helpers.params import IDEAL_SENSORS, NOMINAL_BRAKES

OFF = {"bcu": {"gma_rate_nm_per_s": 0.0, "rear_split_max_nm": 1e5}}  # individual control


@pytest.mark.parametrize("strategy", ["proposed", "proposed_plus", "friction_only"])
def test_axle_regulation_cuts_the_yaw_rate_on_split_mu_and_keeps_r13_braking(strategy):
    """Dry left, ice right, nobody steering: the yaw rate is a quarter of what individual
    control of every wheel gives (measured 0.05 against 0.22-0.26 rad/s), z stays above R13's
    5.3.5 floor (measured 0.27-0.30), and no wheel locks."""
    scenario, _ = load("split_mu_50_laden")
    regulated = run_batch(scenario, strategy).metrics
    individual = run_batch(scenario, strategy, overrides=OFF).metrics
    assert regulated["yaw_rate_max_rad_s"] < 0.3 * individual["yaw_rate_max_rad_s"]
    k_low, k_high = surface("ice").mu_peak, surface("dry_asphalt").mu_peak
    assert regulated["z_al"] >= 0.75 * (4 * k_low + k_high) / 5  # UN R13 5.3.5
    assert regulated["wheel_lock_s"] <= 0.1


@pytest.mark.parametrize("strategy", ["proposed", "proposed_plus", "friction_only"])
@pytest.mark.parametrize("bus", ["paper", "shipped"])
def test_axle_regulation_costs_a_uniform_road_nothing(bus, strategy):
    """Dry asphalt, laden: with the axle regulation the stop is at most 1 % longer than with
    individual control of every wheel. On a symmetric bus with ideal sensors (the paper's
    conditions) the two wheels of an axle brake alike and the limits never bind: the stop is the
    same (measured: proposed 14.78 m, proposed_plus 14.31, friction_only 15.61 either way). On
    the shipped bus (brakes differ left/right as built, sensor noise) one wheel of an axle
    enters ABS a few cycles before its partner and the partner is held to it for those cycles;
    measured: proposed 15.14 m against 16.00, proposed_plus 14.69 against 14.82, friction_only
    15.71 against 15.71. Without the brakes' tolerance in the rule-based cap
    (bcu.axle_brake_tolerance_ratio 0) friction_only stopped at 15.93 m (+1.4 %): with the faster
    0.76 L chamber its partner wheel, held at the first wheel's pressure for 17 cycles, lost
    more braking than with the 1 L one. Bounds: paper bus unchanged (0.1 %), shipped 1 %."""
    scenario, _ = load("dry_asphalt_50_laden")
    plant = IDEAL_SENSORS | NOMINAL_BRAKES if bus == "paper" else {}
    a = run_batch(scenario, strategy, overrides={"plant": plant})
    b = run_batch(scenario, strategy, overrides={**OFF, "plant": plant})
    if bus == "paper":
        assert a.metrics["stopping_distance_m"] == pytest.approx(
            b.metrics["stopping_distance_m"], rel=1e-3
        )
    else:
        assert a.metrics["stopping_distance_m"] <= 1.01 * b.metrics["stopping_distance_m"]


# --- the axle regulation's own rules (laws/axle.py), closed form ------------------------


def test_limit_pair_holds_the_higher_wheel_to_the_lower_plus_the_allowance():
    from ebus_bcu.laws.axle import limit_pair

    assert limit_pair(9000.0, 2000.0, 1000.0) == (3000.0, 2000.0)
    assert limit_pair(2000.0, 9000.0, 0.0) == (2000.0, 2000.0)  # select-low
    assert limit_pair(2500.0, 2000.0, 1000.0) == (2500.0, 2000.0)  # within: untouched


def test_gma_allowance_grows_at_its_rate_up_to_its_maximum_and_restarts():
    from ebus_bcu.laws.axle import gma_allowance_nm, rear_allowance_nm
    from ebus_bcu.params import load_bcu_params
    from ebus_bcu.records import ControlMemory

    p = load_bcu_params()
    front_abs, none = (True, False, False, False), (False,) * 4
    memory, allowances = ControlMemory(), []
    for _ in range(300):  # 3 s with a front wheel in ABS
        allowance, gma_s = gma_allowance_nm(memory, front_abs, none, p)
        memory = ControlMemory(gma_s=gma_s)
        allowances.append(allowance)
    dt = p.cycle_s
    assert allowances[0] == pytest.approx(p.gma_initial_nm + p.gma_rate_nm_per_s * dt)
    assert allowances[49] == pytest.approx(p.gma_initial_nm + p.gma_rate_nm_per_s * 50 * dt)
    assert allowances[-1] == p.gma_max_nm
    assert gma_allowance_nm(memory, none, none, p) == (float("inf"), 0.0)  # no front ABS
    fl_out = (True, False, False, False)  # an excluded sensor: the actuation's rule instead
    assert gma_allowance_nm(memory, front_abs, fl_out, p)[0] == float("inf")
    rear_abs = (False, False, False, True)
    assert rear_allowance_nm(rear_abs, none, p) == p.rear_split_max_nm
    assert rear_allowance_nm(rear_abs, (False, False, True, False), p) == float("inf")
    assert rear_allowance_nm(front_abs, none, p) == float("inf")


TOLERANCE = 0.1  # bcu.yaml axle_brake_tolerance_ratio, as shipped (pinned below)
CAP_NM = 2000.0 * (1.0 + TOLERANCE) + 1000.0


@pytest.mark.parametrize(
    ("override", "target", "measured_high", "want"),
    [
        ("exhaust", None, 9000.0, ("exhaust", None)),  # its own release goes through
        ("hold", None, 2500.0, ("hold", None)),  # a hold below the cap stays a hold
        ("hold", None, 5000.0, (None, CAP_NM)),  # a hold above the cap exhausts to it
        ("inflate", None, 2500.0, (None, CAP_NM)),  # an inflate goes up to the cap only
        (None, 8000.0, 2500.0, (None, CAP_NM)),  # a torque target is capped
        (None, 2800.0, 2500.0, (None, 2800.0)),  # ... unless it is below the cap
        ("hold", None, 3100.0, ("hold", None)),  # within the brakes' tolerance: no cap
    ],
)
def test_rule_based_cap(override, target, measured_high, want):
    """The lower wheel at 2000 N m, the allowance 1000 N m: the cap is 2000 N m widened by the
    brakes' tolerance (10 %) plus the allowance, 3200 N m."""
    from ebus_bcu.laws.axle import cap_rule_based
    from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

    valve = {"inflate": VALVE_INFLATE, "hold": VALVE_HOLD, "exhaust": VALVE_EXHAUST, None: None}
    targets, overrides = [target, None], [valve[override], None]
    measured, demand = (measured_high, 2000.0), (9000.0, 9000.0)
    low_in_abs = (False, True, False, False)
    cap_rule_based((0, 1), 1000.0, measured, demand, low_in_abs, targets, overrides, TOLERANCE)
    assert (overrides[0], targets[0]) == (valve[want[0]], want[1])
    # a higher wheel under its own ABS is left to it
    targets, overrides = [target, None], [valve[override], None]
    both = (True, True, False, False)
    cap_rule_based((0, 1), 1000.0, measured, demand, both, targets, overrides, TOLERANCE)
    assert (overrides[0], targets[0]) == (valve[override], target)
    assert (overrides[1], targets[1]) == (None, None)  # the lower wheel is never touched


def test_the_brakes_tolerance_is_the_shipped_one():
    from ebus_bcu.params import load_bcu_params

    assert load_bcu_params().axle_brake_tolerance_ratio == TOLERANCE
