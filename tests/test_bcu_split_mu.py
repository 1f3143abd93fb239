"""Left/right regulation of the axles (strategies/axle.py: yaw-moment build-up on the front,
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
    conditions) the two wheels of an axle brake alike and the limits hardly act; on the shipped
    bus (brakes differ left/right as built, sensor noise) they even shorten it (measured:
    proposed 15.46 m against 15.87 m, proposed_plus 14.72 against 14.81, friction_only
    15.81 against 15.82)."""
    scenario, _ = load("dry_asphalt_50_laden")
    plant = IDEAL_SENSORS | NOMINAL_BRAKES if bus == "paper" else {}
    a = run_batch(scenario, strategy, overrides={"plant": plant})
    b = run_batch(scenario, strategy, overrides={**OFF, "plant": plant})
    assert a.metrics["stopping_distance_m"] <= 1.01 * b.metrics["stopping_distance_m"]
