"""The ABS warning signal (UN R13 Annex 13 para 4.1): the BCU's lamp logic, the modulator fault
the plant injects, the R13 rows, and the same lamp timing through the ROS graph.

The lamp logic lives in ebus_bcu/stages/warning.py (its docstring is the rule); these tests step
the pure BCU with plain inputs, then the whole bus on the batch engine and the graph.
"""

from __future__ import annotations

import dataclasses

import pytest

from ebus_bcu.bcu import frame_signals, initial_state, step
from ebus_bcu.params import load_bcu_params
from ebus_bcu.pressure import predicted_pressure_pa
from ebus_bcu.records import BcuInputs
from ebus_bcu.stages import warning
from ebus_msgs_py.can import matrix
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE
from ebus_sim.config.scenario import ScenarioError, parse

P = load_bcu_params(overrides={"strategy": "proposed"})
V_MPS = 13.9  # 50 km/h
DECEL_MPS2 = 5.0  # a firm stop, for the runs with a falling speed
BRAKING_PA = 3e5  # foot-valve and chamber pressure of that stop (no wheel slips: no ABS)


def inputs(n: int, **changes) -> BcuInputs:
    """Cycle ``n`` of a bus rolling at 50 km/h, pedal released, chambers empty, every CAN link
    valid (changes: field values, by name)."""
    w = V_MPS / P.wheel_radius_m
    base = BcuInputs(
        t_s=n * P.cycle_s,
        wheel_speed_rad_s=(w, w, w, w),
        chamber_pressure_pa=(0.0, 0.0, 0.0, 0.0),
        foot_valve_pressure_pa=0.0,
        accel_x_mps2=0.0,
        yaw_rate_rad_s=0.0,
        vcu_demand_valid=True,
        regen_allowance_valid=True,
        regen_enable=True,
        regen_allowance_nm=2000.0,
        mcu_valid=True,
        mcu_avail_regen_nm=2000.0,
        mcu_avail_drive_nm=2000.0,
    )
    return dataclasses.replace(base, **changes)


def run(cycles: int, at=inputs, params=P):
    """Step the BCU ``cycles`` times with ``at(n)``; the outputs of every cycle."""
    state, outs = initial_state(params), []
    for n in range(cycles):
        state, out = step(state, at(n), params)
        outs.append(out)
    return outs


def first(outs, predicate) -> int | None:
    return next((n for n, o in enumerate(outs) if predicate(o)), None)


# --- the self-check --------------------------------------------------------------------------
def test_lamp_is_lit_when_energised_the_valves_cycle_once_and_it_goes_out_after_the_check():
    outs = run(40)
    assert outs[0].abs_warning_lamp
    # the power-up valve cycle: hold, then exhaust, on each modulator in turn, one at a time
    expected = [VALVE_INFLATE] * 4
    seen = []
    for n, (wheel, cmd) in enumerate(warning.VALVE_CYCLE):
        want = list(expected)
        want[wheel] = cmd
        seen.append(outs[n].valve_cmd)
        assert list(outs[n].valve_cmd) == want, n
    assert len(seen) == 2 * 4
    assert all(o.valve_cmd == (VALVE_INFLATE,) * 4 for o in outs[len(seen) :])
    # out once every sensor gave a plausible signal for warning_sensor_check_s
    off = first(outs, lambda o: not o.abs_warning_lamp)
    assert off == round(P.warning_sensor_check_s / P.cycle_s) - 1
    assert not any(o.abs_warning_lamp for o in outs[off:])
    assert frame_signals(outs[0], P)["BCU_Status"]["AbsWarningLamp"] == 1.0
    assert frame_signals(outs[-1], P)["BCU_Status"]["AbsWarningLamp"] == 0.0


def test_the_check_needs_a_signal_from_every_sensor_a_standing_bus_keeps_the_lamp_lit():
    outs = run(50, lambda n: inputs(n, wheel_speed_rad_s=(0.0,) * 4))
    assert all(o.abs_warning_lamp for o in outs)
    # one wheel without a signal is enough to keep it lit
    w = V_MPS / P.wheel_radius_m
    outs = run(50, lambda n: inputs(n, wheel_speed_rad_s=(w, w, 0.0, w)))
    assert all(o.abs_warning_lamp for o in outs)


def test_braking_from_the_first_cycle_defers_the_valve_cycle_and_keeps_the_lamp_lit():
    braking = 6e5  # foot-valve pressure, Pa

    def at(n: int) -> BcuInputs:
        p = braking if n < 30 else 0.0
        return inputs(n, foot_valve_pressure_pa=p, chamber_pressure_pa=(p,) * 4)

    outs = run(60, at)
    # no test pulse while the driver brakes: the valves are the strategy's (pass-through)
    assert all(o.valve_cmd == (VALVE_INFLATE,) * 4 for o in outs[:30])
    assert all(o.abs_warning_lamp for o in outs[:30])
    # after the release the cycle runs and the lamp goes out
    assert outs[30].valve_cmd == (VALVE_HOLD, VALVE_INFLATE, VALVE_INFLATE, VALVE_INFLATE)
    off = first(outs, lambda o: not o.abs_warning_lamp)
    assert off is not None and off == 30 + len(warning.VALVE_CYCLE) - 1
    assert not any(o.abs_warning_lamp for o in outs[off:])


def test_a_brake_application_during_the_valve_cycle_hands_the_valves_back_and_restarts_it():
    def at(n: int) -> BcuInputs:
        p = 6e5 if 3 <= n < 10 else 0.0
        return inputs(n, foot_valve_pressure_pa=p)

    outs = run(40, at)
    assert all(
        VALVE_EXHAUST not in o.valve_cmd and VALVE_HOLD not in o.valve_cmd for o in outs[4:10]
    )
    assert outs[10].valve_cmd[0] == VALVE_HOLD  # from the first step again
    off = first(outs, lambda o: not o.abs_warning_lamp)
    assert off == 10 + len(warning.VALVE_CYCLE) - 1


def test_no_abs_never_cycles_its_valves_and_keeps_the_lamp_lit():
    outs = run(40, params=load_bcu_params(overrides={"strategy": "no_abs"}))
    assert all(o.valve_cmd == (VALVE_INFLATE,) * 4 for o in outs)
    assert all(o.abs_warning_lamp for o in outs)


# --- faults ------------------------------------------------------------------------------------
def decelerating(n: int, frozen_wheel: int | None = None, from_n: int = 30) -> BcuInputs:
    """A bus braking at DECEL_MPS2 from cycle 20 on (all wheels at the body's speed), one sensor
    optionally frozen from ``from_n``."""
    t_brake = max(0, n - 20) * P.cycle_s
    v = V_MPS - DECEL_MPS2 * t_brake
    w = [v / P.wheel_radius_m] * 4
    if frozen_wheel is not None and n >= from_n:
        w[frozen_wheel] = (V_MPS - DECEL_MPS2 * (from_n - 20) * P.cycle_s) / P.wheel_radius_m
    braking = n >= 20
    return inputs(
        n,
        wheel_speed_rad_s=tuple(w),
        accel_x_mps2=-DECEL_MPS2 if braking else 0.0,
        foot_valve_pressure_pa=BRAKING_PA if braking else 0.0,
        chamber_pressure_pa=(BRAKING_PA if braking else 0.0,) * 4,
    )


def test_a_wheel_speed_sensor_fault_lights_the_lamp_and_it_stays_lit():
    healthy = run(80, decelerating)
    assert not any(o.abs_warning_lamp for o in healthy[20:])
    outs = run(80, lambda n: decelerating(n, frozen_wheel=1))
    lit = first(outs[20:], lambda o: o.abs_warning_lamp)
    assert lit is not None
    n_lit = 20 + lit
    assert outs[n_lit].fault_sensor_mask == 0b0010
    assert 30 < n_lit <= 30 + 10  # the frozen reading is found within 100 ms
    assert all(o.abs_warning_lamp for o in outs[n_lit:])


def test_an_mcu_or_vcu_loss_falls_back_but_does_not_light_the_lamp():
    outs = run(
        100,
        lambda n: decelerating(n)
        if n < 40
        else dataclasses.replace(decelerating(n), mcu_valid=False),
    )
    assert outs[60].fault_mcu and outs[60].fallback_active
    assert not any(o.abs_warning_lamp for o in outs[10:])
    outs = run(100, lambda n: dataclasses.replace(decelerating(n), vcu_demand_valid=n < 40))
    assert outs[60].fault_vcu
    assert not any(o.abs_warning_lamp for o in outs[10:])


def test_follows_judges_a_chamber_against_its_command():
    p0, supply = 4e5, 7e5
    n = warning.commands_in_transit(P) + 1
    ex = predicted_pressure_pa(VALVE_EXHAUST, p0, supply, VALVE_EXHAUST, P)
    inf = predicted_pressure_pa(VALVE_INFLATE, p0, supply, VALVE_INFLATE, P)
    assert warning.follows((VALVE_EXHAUST,) * n, p0, ex, supply, P) is True
    assert warning.follows((VALVE_EXHAUST,) * n, p0, p0, supply, P) is False  # stays up
    assert warning.follows((VALVE_EXHAUST,) * n, p0, p0 + 20e3, supply, P) is False  # rises
    assert warning.follows((VALVE_INFLATE,) * n, p0, inf, supply, P) is True
    assert warning.follows((VALVE_INFLATE,) * n, p0, p0, supply, P) is False
    assert warning.follows((VALVE_HOLD,) * n, p0, p0 + 3e3, supply, P) is True  # sensor noise
    assert warning.follows((VALVE_HOLD,) * n, p0, p0 + 25e3, supply, P) is False
    # a command that changed within the sample interval is not judged
    assert warning.follows((VALVE_EXHAUST,) + (VALVE_HOLD,) * (n - 1), p0, p0, supply, P) is None
    # nor a chamber that has (almost) nowhere to go: empty and exhausting, full and inflating
    assert warning.follows((VALVE_EXHAUST,) * n, 2e3, 2e3, supply, P) is None
    assert warning.follows((VALVE_INFLATE,) * n, supply - 1e3, supply - 1e3, supply, P) is None


def test_a_chamber_that_does_not_follow_its_valve_for_the_stated_time_is_a_modulator_fault():
    """A held modulator whose chamber keeps rising (an open circuit: the valve passes the driver's
    pressure): the lamp lights after warning_modulator_fault_s of mismatch, on that wheel only."""
    outs = run(30)  # the check passed
    assert not outs[-1].abs_warning_lamp
    state = initial_state(P)
    for n in range(30):
        state, _ = step(state, inputs(n), P)
    est_state = state.warning
    # now drive warning.update directly: fr held while its pressure climbs 30 kPa per cycle
    from ebus_bcu.stages.estimate import estimate

    pressure = 1e5
    lit_at = None
    for k in range(30):
        n = 30 + k
        inp = inputs(n, foot_valve_pressure_pa=7e5, chamber_pressure_pa=(1e5, pressure, 1e5, 1e5))
        _, est = estimate(state.estimator, inp, P)
        cmds = (VALVE_HOLD,) * 4
        est_state, verdict = warning.update(est_state, inp, est, cmds, P)
        pressure += 30e3
        if verdict.lamp and lit_at is None:
            lit_at = k
            assert verdict.modulator_fault_mask == 0b0010
    # judged from the third sample on (two equal commands sent, two samples), ten mismatches
    need = round(P.warning_modulator_fault_s / P.cycle_s)
    assert lit_at == warning.commands_in_transit(P) + need


# --- the plant's modulator fault ---------------------------------------------------------------
def _plant(mode: str, at_s: float = 0.2):
    from ebus_plant.params import default_params_path, load_plant_params
    from ebus_plant.simulator import PlantSimulator

    params = load_plant_params(
        default_params_path("laden"), overrides={"sensor.pressure_noise_pa": 0.0}
    )
    scenario = {
        "initial_speed_kmh": 30.0,
        "road": {"surface": "dry_asphalt"},
        "driver": {"brake_at_s": 0.0, "pedal": 0.5, "pedal_rise_s": 0.0},
        "duration_s": 5.0,
        "modulator_faults": [
            {"kind": "modulator_fault", "wheel": "fr", "at_s": at_s, "mode": mode}
        ],
    }
    return PlantSimulator(params, scenario, 0.6)


def test_an_open_circuit_modulator_passes_the_drivers_pressure_whatever_it_is_commanded():
    sim = _plant("open_circuit")
    for _ in range(20):  # 0.2 s of inflate: every chamber fills
        sim.advance_cycle((VALVE_INFLATE,) * 4, 0.0)
    filled = sim.sense().chamber_pressure_pa
    for _ in range(20):  # 0.2 s of exhaust: all empty but the broken fr
        sim.advance_cycle((VALVE_EXHAUST,) * 4, 0.0)
    s = sim.sense()
    foot = s.foot_valve_pressure_pa
    assert filled[1] > 0.5 * foot
    assert s.chamber_pressure_pa[1] == pytest.approx(foot, rel=0.02)
    for i in (0, 2, 3):
        assert s.chamber_pressure_pa[i] < 0.05 * foot


def test_a_stuck_hold_modulator_keeps_its_chamber_air():
    sim = _plant("stuck_hold", at_s=0.05)
    for _ in range(5):
        sim.advance_cycle((VALVE_INFLATE,) * 4, 0.0)
    for _ in range(3):  # past the fault plus the solenoid and hose delays
        sim.advance_cycle((VALVE_INFLATE,) * 4, 0.0)
    held = sim.sense().chamber_pressure_pa[1]
    for _ in range(20):
        sim.advance_cycle((VALVE_INFLATE,) * 4, 0.0)
    s = sim.sense()
    assert s.chamber_pressure_pa[1] == pytest.approx(held, abs=1.0)
    assert s.chamber_pressure_pa[0] > held + 1e5  # the healthy ones kept filling
    for _ in range(20):
        sim.advance_cycle((VALVE_EXHAUST,) * 4, 0.0)
    s = sim.sense()
    assert s.chamber_pressure_pa[1] == pytest.approx(held, abs=1.0)
    assert s.chamber_pressure_pa[0] < 1e4


def test_a_modulator_fault_in_a_scenario_names_a_bad_mode():
    base = "initial_speed_kmh: 50\nroad: {surface: wet_asphalt}\n"
    ok = parse(base + "faults: [{kind: modulator_fault, wheel: rl, at_s: 1.0, mode: stuck_hold}]\n")
    assert ok.modulator_faults() == [
        {"kind": "modulator_fault", "wheel": "rl", "at_s": 1.0, "mode": "stuck_hold"}
    ]
    with pytest.raises(ScenarioError, match=r"faults\.0\.mode"):
        parse(base + "faults: [{kind: modulator_fault, wheel: rl, at_s: 1.0, mode: melted}]\n")


# --- the R13 rows and the graph ----------------------------------------------------------------
def test_the_dbc_carries_the_lamp_in_a_free_bit_of_bcu_status():
    frame = matrix().frame("BCU_Status")
    sig = frame.signals["AbsWarningLamp"]
    assert (sig.minimum, sig.maximum, sig.scale) == (0.0, 1.0, 1.0)
    db_sig = next(s for s in matrix()._messages["BCU_Status"].signals if s.name == "AbsWarningLamp")
    assert (db_sig.start, db_sig.length) == (40, 1)
    assert "VCU" in db_sig.receivers


@pytest.mark.parametrize("strategy", ["proposed", "friction_only"])
def test_the_para_4_1_rows_pass(strategy):
    from ebus_sim.studies.r13.warning import FAULT_TO_LAMP_LIMIT_S, warning_rows

    rows = warning_rows(strategy)
    assert [r.id for r in rows] == ["4.1"] * 4
    texts = [r.text for r in rows]
    assert "self-check" in texts[0] and "sensor" in texts[1]
    assert "modulator" in texts[2] and "MCU" in texts[3]
    for r in rows:
        assert r.passed, (r.id, r.detail)
        assert r.strategy == strategy and r.unit == "s" and r.runs
        assert r.to_json()["id"] == r.id
    check, sensor, modulator, mcu = rows
    assert check.value == pytest.approx(P.warning_sensor_check_s, abs=0.02)
    assert 0.0 < sensor.value <= FAULT_TO_LAMP_LIMIT_S
    assert P.warning_modulator_fault_s <= modulator.value <= FAULT_TO_LAMP_LIMIT_S
    assert mcu.value == 0.0


def test_a_run_without_the_fault_fails_the_fault_row():
    """The row can fail: the modulator scenario without its fault never lights the lamp."""
    from ebus_sim.config.scenario import load
    from ebus_sim.studies.r13.warning import MODULATOR_SCENARIO, batch_lamp, fault_row

    sc, _ = load(MODULATOR_SCENARIO)
    _, lamp = batch_lamp(sc.model_copy(update={"faults": ()}), "proposed")
    row = fault_row(sc, lamp, "proposed", "modulator_fault", "modulator")
    assert not row.passed and row.value is None


def test_the_graph_gives_the_batch_engines_lamp_timing(tmp_path, domain_id):
    from ebus_msgs_py.topics import CAN_BCU
    from ebus_sim.engines.runner import run_scenario
    from ebus_sim.recording.reader import read_messages
    from ebus_sim.studies.r13.warning import MODULATOR_SCENARIO, batch_lamp, lamp_timeline

    out = tmp_path / "warning.mcap"
    run_scenario(MODULATOR_SCENARIO, "proposed", out=out, domain_id=domain_id)
    by_topic, report = read_messages(out, [CAN_BCU.name])
    assert not report.truncated, report.describe()
    graph = lamp_timeline((m.log_time_ns, bytes(m.decoded.data)) for m in by_topic[CAN_BCU.name])
    _, batch = batch_lamp(MODULATOR_SCENARIO, "proposed")
    assert graph.lamp[0] and any(not lit for lit in graph.lamp) and graph.lamp[-1]
    assert graph == batch
