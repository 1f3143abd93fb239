"""Metrics against closed forms: a constant-deceleration stop (MFDD, z_AL, distance, time), a
locked wheel (lock time), deep slip and truth ABS activity on synthetic traces with known
excursions and releases, epsilon against an Appendix 2 k, air share, energy sign, the runs that
never cross a threshold, and the MCAP path."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from ebus_bcu.strategies import STRATEGIES
from ebus_sim.analysis.metrics import (
    METRIC_KEYS,
    MetricParams,
    abs_activity,
    compute_metrics,
    metrics_from_mcap,
    write_metrics_json,
)
from ebus_sim.analysis.series import (
    OLD_POWERTRAIN_NAMES,
    RunSeries,
    latest_status_at,
    series_from_mcap,
)
from ebus_sim.config import k_table
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch
from helpers.synth import constant_deceleration_run, write_run_mcap

A = 6.0  # m/s^2
V0 = 60 / 3.6
DT = 0.01


def test_constant_deceleration_closed_forms():
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A, mu_peak=0.8)
    m = compute_metrics(run)
    p = MetricParams()
    onset = int(np.nonzero(run.pedal > 0)[0][0])
    v_on = float(run.vx_mps[onset])
    assert m["brake_onset_s"] == pytest.approx(run.t_s[onset])
    # standstill at v <= standstill_mps: s = (v_on^2 - v_s^2) / 2a, t = (v_on - v_s) / a
    assert m["stopping_time_s"] == pytest.approx((v_on - p.standstill_mps) / A, rel=1e-9)
    assert m["stopping_distance_m"] == pytest.approx(
        (v_on**2 - p.standstill_mps**2) / (2 * A), rel=1e-4
    )
    # UN R13: for a constant deceleration MFDD is that deceleration
    assert m["mfdd_mps2"] == pytest.approx(A, rel=1e-4)
    # z_AL = 0.849 / t(45 -> 15 km/h), v linear in t: exact
    t_m = (45 - 15) / 3.6 / A
    assert m["z_al"] == pytest.approx(0.849 / t_m, rel=1e-9)
    assert m["z_al"] == pytest.approx(A / 9.81, rel=1e-3)
    assert m["k_road"] == pytest.approx(0.8, rel=1e-12)
    assert m["epsilon_peak"] == pytest.approx(m["z_al"] / 0.8, rel=1e-9)
    assert m["wheel_lock_s"] == 0.0
    assert m["max_slip"] == pytest.approx(dict.fromkeys(("fl", "fr", "rl", "rr"), 0.1))
    assert m["deep_slip_s"] == 0.0
    # the applied torque never falls: no truth ABS, though the BCU's flags say so all along
    assert m["abs_active_s"] == 0.0
    assert m["bcu_abs_active_s"] == pytest.approx(v_on / A, abs=2 * DT)
    assert m["slip_rms"] is None and "anti-lock" in m["notes"]["slip_rms"]
    # air: 0.2 NL per braking sample out of 575 NL free air
    braking = (run.t_s >= 0.5) & (run.vx_mps > 0)
    assert m["air_used_nl"] == pytest.approx(0.2 * np.count_nonzero(braking), rel=1e-12)
    assert m["air_used_share"] == pytest.approx(m["air_used_nl"] / 575.0, rel=1e-12)
    # no plant parameters with the run: no k_M, and the note says so
    assert m["epsilon"] is None and m["k_m"] is None and "plant parameters" in m["notes"]["epsilon"]
    assert "plant parameters" in m["notes"]["regen_potential_j"]
    assert m["regen_potential_j"] is None and m["regen_share"] is None
    assert set(m["notes"]) == {
        "epsilon",
        "k_m",
        "slip_rms",
        "slip_target_rms",
        "bcu_abs_warning_s",
        "regen_potential_j",
        "regen_share",
        # no plant parameters (compressor delivery) and no valve commands in this run
        "compressor_on_s",
        "compressor_recharge_s",
        "valve_switches",
        "solenoid_switches",
        "exhaust_events",
        "valve_switch_rate_hz",
    }
    # no truth ABS: all the energy is before ABS
    assert m["regen_energy_j"] > 0
    assert m["regen_pre_abs_j"] == m["regen_energy_j"]
    assert m["regen_abs_j"] == m["regen_post_abs_j"] == 0.0
    assert set(METRIC_KEYS) <= set(m)


@pytest.mark.parametrize("decel_mps2", [2.0, 4.5, 7.0])
@pytest.mark.parametrize("v0_kmh", [50.0, 80.0])
def test_z_al_and_mfdd_on_constant_deceleration_within_half_a_percent(v0_kmh, decel_mps2):
    """Issue 11: closed forms within 0.5 %: MFDD = a, z_AL = a / g (R13's 0.849 = 30/3.6/9.81)."""
    run = constant_deceleration_run(v0_mps=v0_kmh / 3.6, decel_mps2=decel_mps2)
    m = compute_metrics(run)
    assert m["mfdd_mps2"] == pytest.approx(decel_mps2, rel=5e-3)
    assert m["z_al"] == pytest.approx(decel_mps2 / 9.81, rel=5e-3)


def test_mfdd_uses_distance_between_0_8_and_0_1_v0():
    # two-phase stop: 3 m/s^2 down to 0.5 v0, then 9 m/s^2; closed form from the definition
    v0, a1, a2 = 20.0, 3.0, 9.0
    t1 = 0.5 * v0 / a1
    t = np.arange(0.0, t1 + 0.5 * v0 / a2 + 0.3, 1e-3)
    v = np.where(t < t1, v0 - a1 * t, np.maximum(0.5 * v0 - a2 * (t - t1), 0.0))
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    run = _plain_run(t, v, x)
    vb, ve = 0.8 * v0, 0.1 * v0
    s_be = (vb**2 - (0.5 * v0) ** 2) / (2 * a1) + ((0.5 * v0) ** 2 - ve**2) / (2 * a2)
    expected = ((vb * 3.6) ** 2 - (ve * 3.6) ** 2) / (25.92 * s_be)
    assert compute_metrics(run)["mfdd_mps2"] == pytest.approx(expected, rel=1e-4)


def test_locked_wheel_counts_lock_time_above_15_kmh():
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A, lock_wheels=(2,))
    m = compute_metrics(run)
    locked_from = run.t_s[np.nonzero(run.slip[:, 2] > 0.99)[0][0]]
    below_15 = run.t_s[0] + 0.5 + (V0 - 15 / 3.6) / A  # brake_at_s = 0.5
    assert m["wheel_lock_s"] == pytest.approx(below_15 - locked_from, abs=2 * DT)
    assert m["wheel_lock_s_per_wheel"]["rl"] == m["wheel_lock_s"]
    assert m["wheel_lock_s_per_wheel"]["fl"] == 0.0
    assert m["max_slip"]["rl"] == 1.0
    # a locked wheel is deep past the peak too (slip 1 > 2 slip_opt), from the same instant
    # (one sample later: deep slip counts while the pedal is applied, and it starts at 0)
    assert m["deep_slip_s_per_wheel"]["rl"] == pytest.approx(m["wheel_lock_s"] - DT)
    assert m["deep_slip_s"] == m["deep_slip_s_per_wheel"]["rl"]
    assert m["deep_slip_s_per_wheel"]["fl"] == 0.0
    # truth only: the lock is the plant's slip; its wheel speeds and an ECU radius play no part
    m_w = compute_metrics(dataclasses.replace(run, wheel_speed_rad_s=np.zeros_like(run.slip)))
    assert m_w["wheel_lock_s"] == m["wheel_lock_s"]
    assert (
        compute_metrics(dataclasses.replace(run, slip=np.zeros_like(run.slip)))["wheel_lock_s"]
        == 0.0
    )


def test_slip_statistics_ignore_standstill():
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    slip = run.slip.copy()
    slip[run.vx_mps < 0.5] = 1.0  # slip is ill-defined at rest: whatever it says is ignored
    m = compute_metrics(dataclasses.replace(run, slip=slip))
    assert max(m["max_slip"].values()) == pytest.approx(0.1)


def test_without_bcu_flags_only_the_bcu_metric_is_missing():
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    with_flags = compute_metrics(run)
    m = compute_metrics(dataclasses.replace(run, bcu_abs_active=None))
    assert m["bcu_abs_active_s"] is None and "BCU_Status" in m["notes"]["bcu_abs_active_s"]
    for key in ("abs_active_s", "slip_rms", "deep_slip_s", "wheel_lock_s", "max_slip"):
        assert m[key] == with_flags[key], key


def test_without_the_truth_channels_the_truth_metrics_are_none_with_a_reason():
    run = dataclasses.replace(
        constant_deceleration_run(v0_mps=V0, decel_mps2=A),
        slip_opt=None,
        applied_brake_torque_nm=None,
        reservoir_free_air_nl=None,
    )
    m = compute_metrics(run)
    for key in ("abs_active_s", "slip_rms", "deep_slip_s", "air_used_share"):
        assert m[key] is None and m["notes"][key], key
    assert m["max_slip"]["fl"] == pytest.approx(0.1) and m["wheel_lock_s"] == 0.0


def test_thresholds_never_crossed_give_none_with_a_reason():
    slow = constant_deceleration_run(v0_mps=40 / 3.6, decel_mps2=A)
    m = compute_metrics(slow)
    for key in ("z_al", "epsilon", "epsilon_peak", "k_road", "k_m"):
        assert m[key] is None and "45 km/h" in m["notes"][key], key
    assert m["mfdd_mps2"] == pytest.approx(A, rel=1e-4)

    full = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    cut = int(np.searchsorted(-full.vx_mps, -5.0))  # the run ends while still at 5 m/s
    m = compute_metrics(_truncate(full, cut))
    assert m["stopped"] is False
    assert m["stopping_distance_m"] is None and "standstill" in m["notes"]["stopping_distance_m"]
    assert m["mfdd_mps2"] is None and "0.1 v0" in m["notes"]["mfdd_mps2"]
    assert m["z_al"] is None

    no_pedal = dataclasses.replace(full, pedal=np.zeros_like(full.pedal))
    m = compute_metrics(no_pedal)
    assert m["stopping_time_s"] is None and "pedal" in m["notes"]["stopping_time_s"]


def test_regen_energy_keeps_its_sign():
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    m = compute_metrics(run)
    assert m["regen_energy_j"] > 0
    recovered = -np.trapezoid(run.battery_discharge_power_w, run.t_s)
    assert m["regen_energy_j"] == pytest.approx(recovered)
    driving = dataclasses.replace(
        run,
        battery_discharge_power_w=-run.battery_discharge_power_w,
        battery_net_discharge_energy_j=None,
    )
    assert compute_metrics(driving)["regen_energy_j"] == pytest.approx(-m["regen_energy_j"])


def test_recordings_with_the_old_powertrain_names_give_the_same_regen_energy(tmp_path):
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    new, old = tmp_path / "new.mcap", tmp_path / "old.mcap"
    write_run_mcap(new, run)
    write_run_mcap(old, run, powertrain_names=OLD_POWERTRAIN_NAMES)
    got = series_from_mcap(old)
    assert got.battery_net_discharge_energy_j is not None
    assert got.battery_discharge_power_w is not None
    assert metrics_from_mcap(old)["regen_energy_j"] == metrics_from_mcap(new)["regen_energy_j"]
    assert metrics_from_mcap(new)["regen_energy_j"] > 0


def test_metrics_from_a_recording_equal_the_in_memory_ones(tmp_path):
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A, lock_wheels=(1,))
    path = tmp_path / "run.mcap"
    write_run_mcap(path, run, scenario_yaml="name: closed_form\n")
    series = series_from_mcap(path)
    np.testing.assert_allclose(series.vx_mps, run.vx_mps, rtol=1e-12)
    np.testing.assert_array_equal(series.bcu_abs_active, run.bcu_abs_active)
    np.testing.assert_array_equal(series.slip_opt, run.slip_opt)
    np.testing.assert_array_equal(series.applied_brake_torque_nm, run.applied_brake_torque_nm)
    assert series.lambda_star == run.lambda_star
    assert series.scenario == "closed_form"
    # the recording's BCU_Status frames carry the warning lamp (off): the in-memory run with it
    mine = compute_metrics(dataclasses.replace(run, bcu_abs_warning=np.zeros(run.t_s.size, bool)))
    got = metrics_from_mcap(path)
    assert set(got) - {"source"} == set(mine)
    for key in mine:
        if key in ("scenario", "notes"):
            continue
        if isinstance(mine[key], dict):
            assert got[key].keys() == mine[key].keys(), key
            for w, v in mine[key].items():
                assert got[key][w] == (v if v is None else pytest.approx(v, rel=1e-9)), key
        elif isinstance(mine[key], float):
            assert got[key] == pytest.approx(mine[key], rel=1e-6), key
        else:
            assert got[key] == mine[key], key


def test_metrics_json_is_strict_and_complete(tmp_path):
    m = compute_metrics(constant_deceleration_run(v0_mps=40 / 3.6, decel_mps2=A))
    out = tmp_path / "m.json"
    write_metrics_json(m, out)
    doc = json.loads(out.read_text())
    assert set(METRIC_KEYS) <= set(doc)
    assert doc["z_al"] is None and doc["notes"]["z_al"]


def test_run_series_refuses_bad_shapes():
    run = constant_deceleration_run()
    with pytest.raises(ValueError, match="slip"):
        dataclasses.replace(run, slip=run.slip[:, :3])
    with pytest.raises(ValueError, match="vx_mps"):
        dataclasses.replace(run, vx_mps=run.vx_mps[:-1])


def _truncate(run: RunSeries, n: int) -> RunSeries:
    kwargs = {}
    for f in dataclasses.fields(run):
        v = getattr(run, f.name)
        kwargs[f.name] = v[:n] if isinstance(v, np.ndarray) and f.name != "lambda_star" else v
    return RunSeries(**kwargs)


def _plain_run(t, v, x) -> RunSeries:
    z = np.zeros_like(t)
    z4 = np.zeros((t.size, 4))
    return RunSeries(
        t_s=t,
        vx_mps=v,
        x_m=x,
        y_m=z,
        yaw_rate_rad_s=z,
        wheel_speed_rad_s=z4,
        slip=z4,
        brake_torque_nm=z4,
        pedal=np.ones_like(t),
        steer_rad=z,
    )


def test_metrics_from_a_cut_recording_use_the_readable_part(tmp_path):
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    path = tmp_path / "run.mcap"
    write_run_mcap(path, run)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    series = series_from_mcap(cut)
    assert 2 <= series.t_s.size < run.t_s.size
    np.testing.assert_allclose(series.vx_mps, run.vx_mps[: series.t_s.size], rtol=1e-12)
    m = compute_metrics(series)
    assert set(METRIC_KEYS) <= set(m)


# ---------------------------------------------------------------------------------------------
# slip against the surface's optimum, deep slip, truth ABS activity (issue 11)


def _with_excursion(run: RunSeries, wheel: int, t0: float, t1: float, slip: float) -> RunSeries:
    s = run.slip.copy()
    s[(run.t_s >= t0) & (run.t_s < t1), wheel] = slip
    return dataclasses.replace(run, slip=s)


def test_deep_slip_time_counts_a_known_excursion_above_15_kmh():
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A, slip_opt=0.1)
    # 0.30 s at slip 0.25 > 2 x 0.1 on fr, while the bus is above 15 km/h (brake at 0.5 s)
    deep = _with_excursion(run, 1, 1.0, 1.3, 0.25)
    # one at slip 0.19 < 0.2 (not deep) on fl, and one below 15 km/h on rr (not counted)
    deep = _with_excursion(deep, 0, 1.0, 1.5, 0.19)
    t_slow = 0.5 + (V0 - 15 / 3.6) / A
    deep = _with_excursion(deep, 3, t_slow + 0.05, t_slow + 0.4, 0.9)
    m = compute_metrics(deep)
    assert m["deep_slip_s_per_wheel"]["fr"] == pytest.approx(0.30, abs=DT / 2)
    assert m["deep_slip_s_per_wheel"]["fl"] == 0.0
    assert m["deep_slip_s_per_wheel"]["rr"] == 0.0
    assert m["deep_slip_s"] == pytest.approx(0.30, abs=DT / 2)
    assert m["max_slip"]["fr"] == 0.25 and m["max_slip"]["rr"] == pytest.approx(0.1)
    # relative to the surface under the wheel: on a surface peaking at 0.15 it is not deep
    shallow = dataclasses.replace(deep, slip_opt=np.full_like(deep.slip_opt, 0.15))
    assert compute_metrics(shallow)["deep_slip_s"] == 0.0


def _release_run(
    releases: list[tuple[float, float, float, float]],
    wheel: int = 2,
    slip_opt: float = 0.1,
) -> RunSeries:
    """The constant-deceleration stop with releases of ``wheel``'s applied torque: each
    (t_start, t_end, drop as a share of the peak, slip during it)."""
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A, slip_opt=slip_opt)
    torque = run.applied_brake_torque_nm.copy()
    slip = run.slip.copy()
    for t0, t1, drop, s in releases:
        during = (run.t_s >= t0) & (run.t_s < t1)
        torque[during, wheel] *= 1.0 - drop
        slip[during, wheel] = s
    return dataclasses.replace(run, applied_brake_torque_nm=torque, slip=slip)


def test_truth_abs_activity_runs_from_a_release_until_the_exit_time_after_it():
    p = MetricParams()
    run = _release_run([(1.0, 1.2, 0.3, 0.2)])  # 30 % below the peak, slip 2 x slip_opt
    m = compute_metrics(run)
    expected = 0.2 + p.abs_exit_s  # from 1.0 s to 0.5 s after the last released sample
    assert m["abs_active_s_per_wheel"]["rl"] == pytest.approx(expected, abs=1.5 * DT)
    assert m["abs_active_s"] == m["abs_active_s_per_wheel"]["rl"]
    assert m["abs_active_s_per_wheel"]["fl"] == 0.0
    active = abs_activity(run)
    first = run.t_s[np.nonzero(active[:, 2])[0][0]]
    assert first == pytest.approx(1.0, abs=DT)
    # slip RMS against slip_opt over the active samples (all above 15 km/h here):
    # 0.2 s at slip 0.2 (error 0.1), the 0.5 s exit tail at slip 0.1 (error 0)
    on = active[:, 2]
    err = run.slip[on, 2] - 0.1
    assert m["slip_rms"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-12)
    assert m["slip_rms"] == pytest.approx(0.1 * math.sqrt(0.2 / 0.7), rel=0.05)
    assert m["slip_rms_per_wheel"]["rl"] == m["slip_rms"] and m["slip_rms_per_wheel"]["fl"] is None
    # the controller metric: the same samples against lambda* = 0.1 of the synthetic BCU
    assert m["slip_target_rms"] == pytest.approx(m["slip_rms"], rel=1e-12)


def test_two_releases_apart_by_more_than_the_exit_time_are_two_intervals():
    run = _release_run([(1.0, 1.1, 0.3, 0.2), (2.0, 2.1, 0.3, 0.2)])
    m = compute_metrics(run)
    assert m["abs_active_s_per_wheel"]["rl"] == pytest.approx(2 * (0.1 + 0.5), abs=3 * DT)
    close = compute_metrics(_release_run([(1.0, 1.1, 0.3, 0.2), (1.4, 1.5, 0.3, 0.2)]))
    assert close["abs_active_s_per_wheel"]["rl"] == pytest.approx(0.5 + 0.5, abs=2 * DT)


@pytest.mark.parametrize(
    ("release", "why"),
    [
        ((1.0, 1.2, 0.05, 0.2), "a 5 % dip is no release (ratio 10 %)"),
        ((1.0, 1.2, 0.3, 0.02), "a blending hand-over: torque dips at a slip far below the peak"),
    ],
)
def test_what_is_not_anti_lock_control(release, why):
    assert compute_metrics(_release_run([release]))["abs_active_s"] == 0.0, why


def test_truth_abs_activity_ends_with_the_pedal_and_at_standstill():
    run = _release_run([(1.0, 1.2, 0.3, 0.2)])
    pedal = run.pedal.copy()
    pedal[run.t_s >= 1.3] = 0.0
    m = compute_metrics(dataclasses.replace(run, pedal=pedal))
    assert m["abs_active_s_per_wheel"]["rl"] == pytest.approx(0.3, abs=1.5 * DT)
    # a release that starts above 15 km/h (the slip below it does not judge: ill-conditioned)
    # and whose exit time would outlast the stop ends at standstill
    t_stop = 0.5 + V0 / A
    late = _release_run([(t_stop - 0.8, t_stop - 0.3, 0.3, 0.2)])
    assert compute_metrics(late)["abs_active_s"] == pytest.approx(0.8, abs=1.5 * DT)
    too_slow = _release_run([(t_stop - 0.2, t_stop - 0.1, 0.3, 0.2)])
    assert compute_metrics(too_slow)["abs_active_s"] == 0.0


def test_truth_abs_activity_is_actuator_agnostic_and_per_wheel():
    """A motor-only ABS (regen_only) releases both rear wheels through the motor: the applied
    torque of rl and rr falls together, the valves never move; and a wheel released while the
    BCU's flag is off still counts (truth, not the ECU's belief)."""
    run = _release_run([(1.0, 1.2, 0.4, 0.3)], wheel=2)
    torque = run.applied_brake_torque_nm.copy()
    torque[:, 3] = torque[:, 2]
    slip = run.slip.copy()
    slip[:, 3] = slip[:, 2]
    both = dataclasses.replace(
        run,
        applied_brake_torque_nm=torque,
        slip=slip,
        bcu_abs_active=np.zeros_like(run.bcu_abs_active),
    )
    m = compute_metrics(both)
    assert m["abs_active_s_per_wheel"]["rl"] == m["abs_active_s_per_wheel"]["rr"] > 0.6
    assert m["abs_active_s_per_wheel"]["fl"] == m["abs_active_s_per_wheel"]["fr"] == 0.0
    assert m["bcu_abs_active_s"] == 0.0


# ---------------------------------------------------------------------------------------------
# epsilon against the vehicle's k (R13 Annex 13 Appendix 2)


def _with_plant(run: RunSeries, road: dict) -> RunSeries:
    from ebus_sim.config.parameters import node_parameters
    from ebus_sim.config.scenario import load

    scenario, _ = load("wet_asphalt_50_laden")
    params = json.loads(json.dumps(node_parameters(scenario, "proposed", "lockstep"), default=str))
    params["plant"]["road"] = json.dumps(road)
    return dataclasses.replace(run, parameters=params)


K = k_table.VehicleK(
    surface="wet_asphalt",
    k_f=0.52,
    k_r=0.50,
    z_m_f=0.3,
    z_m_r=0.25,
    mass_kg=18000.0,
    front_static_n=60000.0,
    rear_static_n=116580.0,
    h_over_e=0.2,
)


def test_epsilon_is_z_al_over_k_m_of_the_looked_up_vehicle_k(monkeypatch):
    asked = []

    def lookup(plant, surface):
        asked.append((plant, surface))
        return K

    monkeypatch.setattr(k_table, "lookup_k", lookup)
    run = _with_plant(
        constant_deceleration_run(v0_mps=V0, decel_mps2=A), {"surface": "wet_asphalt"}
    )
    m = compute_metrics(run)
    assert asked and asked[0][1] == "wet_asphalt"
    assert asked[0][0].vehicle_mass_kg > 10000  # the run's PlantParams, from its parameters
    z = m["z_al"]
    pg = K.mass_kg * 9.81
    k_m = (
        K.k_f * (K.front_static_n + 0.2 * z * pg) + K.k_r * (K.rear_static_n - 0.2 * z * pg)
    ) / pg
    assert m["k_m"] == pytest.approx(k_m, rel=1e-12)
    assert m["epsilon"] == pytest.approx(z / k_m, rel=1e-12)
    assert m["epsilon_peak"] == pytest.approx(z / 0.8, rel=1e-12)  # the road's peak, apart
    assert "epsilon" not in m["notes"]


def test_epsilon_is_none_with_a_reason_off_a_uniform_road_or_without_a_k(monkeypatch):
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    monkeypatch.setattr(k_table, "lookup_k", lambda plant, surface: K)
    split = compute_metrics(_with_plant(run, {"split": {"left": "dry_asphalt", "right": "ice"}}))
    assert split["epsilon"] is None and "one surface" in split["notes"]["epsilon"]
    assert split["epsilon_peak"] is not None
    monkeypatch.setattr(k_table, "lookup_k", lambda plant, surface: None)
    none = compute_metrics(_with_plant(run, {"surface": "wet_asphalt"}))
    assert none["epsilon"] is None and "lookup_k" in none["notes"]["epsilon"]


# ---------------------------------------------------------------------------------------------
# the BCU's view, kept apart


def test_latest_bcu_status_at_each_sample_and_the_warning_lamp():
    t = np.arange(0.0, 0.1, 0.01)
    on, off = (True, False, False, False), (False,) * 4
    stamps = [0.02, 0.04, 0.06]
    flags, lamp = latest_status_at(t, stamps, [(on, False), (on, True), (off, True)])
    np.testing.assert_array_equal(flags[:, 0], [0, 0, 1, 1, 1, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(lamp, [0, 0, 0, 0, 1, 1, 1, 1, 1, 1])
    flags, lamp = latest_status_at(t, stamps, [(on, None), (on, None), (off, None)])
    assert lamp is None and flags[3, 0]
    assert latest_status_at(t, [], []) == (None, None)
    run = constant_deceleration_run(v0_mps=V0, decel_mps2=A)
    lit = np.zeros(run.t_s.size, dtype=bool)
    lit[100:150] = True
    m = compute_metrics(dataclasses.replace(run, bcu_abs_warning=lit))
    assert m["bcu_abs_warning_s"] == pytest.approx(50 * DT)
    assert compute_metrics(run)["bcu_abs_warning_s"] is None


# ---------------------------------------------------------------------------------------------
# truth ABS activity on real runs (batch engine)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_a_normal_regen_stop_is_no_abs_activity(strategy):
    """30 % pedal on dry asphalt: regen blending hands over to the pneumatic brake near 9 km/h
    (the applied torque dips by a quarter), but no wheel slips towards its peak above 15 km/h
    (at 5 km/h the half-shafts ring at the hand-over, the slip swinging +-0.05, 0.33 slip_opt,
    in friction_only's rear wheels: slip there is ill-conditioned, it judges nothing), and the BCU
    does not enter ABS either (below 6 m/s the wheel-speed noise alone once met its
    deceleration criterion: `ebus_bcu.laws.common.decel_entry_slip`)."""
    scenario, _ = load("normal_regen_stop_50_laden")
    m = run_batch(scenario, strategy).metrics
    assert m["abs_active_s"] == 0.0
    assert m["bcu_abs_active_s"] == 0.0, m["bcu_abs_active_s_per_wheel"]
    assert m["deep_slip_s"] == 0.0 and m["slip_rms"] is None


@pytest.mark.parametrize("strategy", [s for s in STRATEGIES if s != "no_abs"])
def test_truth_abs_activity_follows_the_bcu_on_an_emergency_stop(strategy):
    """Wet asphalt, full pedal: per wheel, the truth agrees with the BCU's own flags within
    what the two definitions differ by. The BCU raises its flag when it enters ABS (on wheel
    deceleration) and holds the pressure below the pedal's: the truth starts with that hold
    (held off), a valve latency later, 0.01-0.06 s here. With the BCU's preference for hold a
    front wheel may be held 1-2 s before its first drop from a peak, so a truth that waited for
    a drop started 0.9-1.9 s late. The BCU drops its flag at its cut-out speed (9 km/h): the
    truth lasts until ``abs_exit_s`` after the last release (whose torque may still be falling
    a few samples after the flag dropped: the chamber exhausts with a lag) or standstill."""
    scenario, _ = load("wet_asphalt_50_laden")
    res = run_batch(scenario, strategy)
    m, s = res.metrics, res.series
    truth_active = abs_activity(s)
    for j, w in enumerate(("fl", "fr", "rl", "rr")):
        truth, bcu = m["abs_active_s_per_wheel"][w], m["bcu_abs_active_s_per_wheel"][w]
        assert bcu - 0.3 <= truth <= bcu + MetricParams().abs_exit_s + 5 * DT, (w, truth, bcu)
        first_truth = s.t_s[np.argmax(truth_active[:, j])]
        first_bcu = s.t_s[np.argmax(s.bcu_abs_active[:, j])]
        assert 0.0 <= first_truth - first_bcu <= 0.4, (w, first_truth, first_bcu)
    no_abs = run_batch(scenario, "no_abs").metrics
    assert no_abs["abs_active_s"] == 0.0 and no_abs["bcu_abs_active_s"] == 0.0
    assert no_abs["deep_slip_s"] > 1.0 and no_abs["wheel_lock_s"] > 1.0


def test_bcu_status_is_decoded_from_a_cycle_through_the_dbc(monkeypatch):
    from ebus_msgs_py.can import CanMatrix, matrix, pack_can_frame
    from ebus_sim.analysis.series import bcu_status_of_cycle

    can = matrix()
    values = {
        "AbsActiveFL": 1,
        "AbsActiveFR": 0,
        "AbsActiveRL": 1,
        "AbsActiveRR": 0,
        "FallbackActive": 0,
        "FaultMcu": 0,
        "FaultVcu": 0,
        "FaultSensorMask": 0,
        "Strategy": 0,
        "VehicleRefSpeed": 36.0,
        "AbsWarningLamp": 0,
    }
    status = pack_can_frame(can.frame("BCU_Status").frame_id, can.encode("BCU_Status", values, 3))
    other = pack_can_frame(0x7FF, bytes(8))
    assert bcu_status_of_cycle(b"") is None
    assert bcu_status_of_cycle(other) is None
    assert bcu_status_of_cycle(other + status) == ((True, False, True, False), False)
    lit = pack_can_frame(
        can.frame("BCU_Status").frame_id,
        can.encode("BCU_Status", {**values, "AbsWarningLamp": 1}, 4),
    )
    assert bcu_status_of_cycle(lit) == ((True, False, True, False), True)
    # a DBC without the lamp (recordings from before it): the lamp is None, the flags still read
    decode = CanMatrix.decode

    def without_lamp(self, fid, data):
        spec, v = decode(self, fid, data)
        v = {k: x for k, x in v.items() if k != "AbsWarningLamp"}
        return spec, v

    monkeypatch.setattr(CanMatrix, "decode", without_lamp)
    assert bcu_status_of_cycle(status) == ((True, False, True, False), None)
