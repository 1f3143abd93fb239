"""Burckhardt surfaces and road layouts (pure)."""

from __future__ import annotations

import math

import pytest

from ebus_plant.road import SURFACES, RoadError, road_from_spec

# Kiencke & Nielsen (2005) / Burckhardt (1993): peak friction of the tabulated surfaces
EXPECTED_PEAK = {
    "dry_asphalt": (1.17, 0.17),
    "wet_asphalt": (0.80, 0.13),
    "dry_concrete": (1.09, 0.16),
    "dry_cobblestone": (1.00, 0.40),
    "wet_cobblestone": (0.38, 0.14),
    "snow": (0.19, 0.06),
}


@pytest.mark.parametrize("name", sorted(EXPECTED_PEAK))
def test_peak_mu_and_slip_match_the_published_curves(name: str) -> None:
    s = SURFACES[name]
    mu_pk, lam_pk = EXPECTED_PEAK[name]
    assert s.mu_peak == pytest.approx(mu_pk, abs=0.02)
    assert s.lambda_peak == pytest.approx(lam_pk, abs=0.02)
    # the peak is a maximum of mu(slip) on a fine grid
    grid = max(s.mu(k / 1000.0) for k in range(1001))
    assert s.mu_peak == pytest.approx(grid, rel=1e-4)
    assert s.mu(0.0) == 0.0


def test_ice_saturates_and_every_surface_slides_below_its_peak() -> None:
    ice = SURFACES["ice"]
    assert ice.mu_peak == pytest.approx(0.05, rel=0.02)
    assert ice.lambda_peak < 0.03
    for s in SURFACES.values():
        assert 0.0 < s.mu_locked <= s.mu_peak + 1e-12


def test_uniform_split_transition_by_contact_patch() -> None:
    uni = road_from_spec({"surface": "wet_asphalt"})
    assert uni.surface_at(1e3, -5.0).name == "wet_asphalt"
    assert uni.mu_peak == pytest.approx(SURFACES["wet_asphalt"].mu_peak)
    split = road_from_spec({"split": {"left": "dry_asphalt", "right": "ice"}})
    assert split.surface_at(10.0, 1.0).name == "dry_asphalt"
    assert split.surface_at(10.0, -1.0).name == "ice"
    assert split.mu_peak_high == pytest.approx(SURFACES["dry_asphalt"].mu_peak)
    assert split.mu_peak_low == pytest.approx(SURFACES["ice"].mu_peak)
    tr = road_from_spec({"transition": {"first": "dry_asphalt", "second": "snow", "at_m": 15}})
    assert tr.surface_at(14.99, 0.0).name == "dry_asphalt"
    assert tr.surface_at(15.0, 0.0).name == "snow"
    assert tr.mu_peak == pytest.approx(SURFACES["snow"].mu_peak)
    assert tr.lambda_peak == pytest.approx(SURFACES["snow"].lambda_peak)
    assert math.isfinite(tr.lambda_peak)


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"surface": "lava"}, "lava"),
        ({"surface": "ice", "split": {}}, "exactly one"),
        ({"split": {"left": "ice"}}, "road.split"),
        ({"transition": {"first": "ice", "second": "snow", "at_m": -1}}, "at_m"),
        ({"transition": {"first": "ice", "second": "snow", "at_m": float("nan")}}, "at_m"),
        ({"checkers": "ice"}, "checkers"),
    ],
)
def test_bad_road_specs_are_refused_by_name(spec: dict, words: str) -> None:
    with pytest.raises(RoadError, match=words):
        road_from_spec(spec)
