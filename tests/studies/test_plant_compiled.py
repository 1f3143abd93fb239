"""The plant's cycle compiled (ebus_plant.compiled) against the same cycle interpreted.

The cycle is written once (ebus_plant.cycle); compiled, it runs those very functions (compiled
from their own code). Exact equality, not a tolerance: every float must come out bit for bit the
same. Checked on every shipped scenario (every road kind, the lane-keeping driver, the modulator
and sensor faults), the state after every cycle, driven by commands that exercise every valve
state and the motor both ways; then whole batch runs; then bad inputs, which must raise what
the reference raises.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

from ebus_plant import compiled, cycle
from ebus_plant.plant import PlantState
from ebus_plant.scenario_wiring import plant_from_parameters
from ebus_plant.simulator import PlantSimulator
from ebus_sim.config.parameters import node_parameters
from ebus_sim.config.scenario import load, shipped_scenarios
from ebus_sim.engines.batch import run_batch

CYCLES = 150  # 1.5 s of each scenario: the pedal's rise, the first ABS cycles


def simulators(monkeypatch, scenario, overrides=None) -> tuple[PlantSimulator, PlantSimulator]:
    """(interpreted, compiled) plants of the same run, as the batch engine builds them."""
    values = node_parameters(scenario, "proposed", "lockstep", overrides)["plant"]
    monkeypatch.setenv(compiled.ENV_SWITCH, "0")
    ref = plant_from_parameters(values).sim
    monkeypatch.setenv(compiled.ENV_SWITCH, "1")
    fast = plant_from_parameters(values).sim
    assert not ref.compiled and fast.compiled
    return ref, fast


def commands(n: int, seed: int) -> list[tuple[tuple[int, ...], float]]:
    """Valve commands drawn per wheel (inflate, hold and exhaust, held a few cycles) and a motor
    torque from full regen to drive."""
    rng = random.Random(seed)
    out, valves = [], (1, 1, 1, 1)
    for k in range(n):
        if k % 3 == 0:
            valves = tuple(rng.choice((1, 0, -1)) for _ in range(4))
        out.append((valves, rng.uniform(-2500.0, 800.0)))
    return out


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_cycle_of_every_scenario_equals_interpreted(monkeypatch, name) -> None:
    scenario, _ = load(name)
    ref, fast = simulators(monkeypatch, scenario)
    for k, (valves, torque) in enumerate(commands(CYCLES, seed=len(name))):
        assert fast.sense() == ref.sense(), f"{name}: cycle {k}: sensors differ"
        ref.advance_cycle(valves, torque)
        fast.advance_cycle(valves, torque)
        assert fast.state == ref.state, f"{name}: cycle {k}: states differ"
        assert fast.finished() == ref.finished()
        if ref.finished():
            break
    assert type(fast.state.compressor_on) is bool
    assert all(type(v) is int for v in fast.state.valve_state + fast.state.valve_cmd_line)


def test_a_supply_cut_mid_run_equals_interpreted(monkeypatch) -> None:
    """A supply_cut fault changes the plant's parameters mid-run (the compressor's flow to 0):
    both paths take it at the same cycle, and from it the reservoir never rises."""
    from ebus_sim.config.scenario import parse

    scenario = parse(
        "initial_speed_kmh: 30\nroad: {surface: wet_asphalt}\nduration_s: 3\n"
        "vehicle: {load: laden}\nfaults: [{kind: supply_cut, at_s: 0.8}]\n"
    )
    start = {"plant": {"brake.reservoir_initial_pressure_pa": 9.0e5}}  # below cut-in: it runs
    ref, fast = simulators(monkeypatch, scenario, start)
    rose_before = rose_after = False
    for valves, torque in commands(200, seed=26):
        before = ref.state.reservoir_pressure_pa
        t_s = ref.t_s
        ref.advance_cycle(valves, torque)
        fast.advance_cycle(valves, torque)
        assert fast.state == ref.state, f"t = {t_s:.2f} s: states differ"
        rose = ref.state.reservoir_pressure_pa > before
        rose_before |= rose and t_s < 0.8
        rose_after |= rose and t_s >= 0.8
        if ref.finished():
            break
    assert rose_before and not rose_after  # the compressor ran, then delivered nothing
    assert fast.params.brake_compressor_free_air_flow_m3_s == 0.0


@pytest.mark.parametrize(
    ("name", "strategy"),
    [
        ("split_mu_50_laden_steer", "proposed_plus"),  # lane keeping, a split road
        ("r13_warning_modulator_wet_50_laden", "proposed"),  # a modulator fault
        ("transition_high_low_50_laden", "friction_only"),
    ],
)
def test_a_whole_batch_run_equals_interpreted(monkeypatch, name, strategy) -> None:
    scenario, _ = load(name)
    runs = {}
    for switch in ("0", "1"):
        monkeypatch.setenv(compiled.ENV_SWITCH, switch)
        runs[switch] = run_batch(scenario, strategy)
    ref, fast = runs["0"], runs["1"]
    assert fast.cycles == ref.cycles
    assert fast.plant.state == ref.plant.state
    for field in ("vx_mps", "y_m", "wheel_speed_rad_s", "chamber_pressure_pa", "motor_torque_nm"):
        assert np.array_equal(getattr(fast.series, field), getattr(ref.series, field)), field
    assert fast.metrics.keys() == ref.metrics.keys()
    for key, value in ref.metrics.items():
        assert fast.metrics[key] == value or (value != value and fast.metrics[key] != value), key


def test_flat_state_round_trip(monkeypatch) -> None:
    scenario, _ = load("split_mu_50_laden_steer")
    ref, _ = simulators(monkeypatch, scenario)
    for valves, torque in commands(30, seed=1):
        ref.advance_cycle(valves, torque)
    s = ref.state
    n_line, n_hose = len(s.line_pressure_pa), len(s.valve_cmd_line) // 4
    assert n_line > 0 and n_hose > 0
    back = cycle.unflatten(cycle.flatten(s, n_line, n_hose), n_line)
    assert isinstance(back, PlantState) and back == s
    assert [type(v) for v in back] == [type(v) for v in s]


@pytest.mark.parametrize(
    ("valves", "torque", "match"),
    [
        ((1, 1, 3, 1), 0.0, r"valve_cmd \(1, 1, 3, 1\)"),
        ((1, 1, 1, 1), float("nan"), "non-finite plant input"),
        ((1, 1, 1, 1), float("inf"), "non-finite plant input"),
    ],
)
def test_a_bad_input_raises_what_interpreted_raises(monkeypatch, valves, torque, match) -> None:
    scenario, _ = load("wet_asphalt_50_laden")
    ref, fast = simulators(monkeypatch, scenario)
    for v, t in commands(20, seed=2):
        ref.advance_cycle(v, t)
        fast.advance_cycle(v, t)
    before = fast.state
    with pytest.raises(ValueError, match=match) as want:
        ref.advance_cycle(valves, torque)
    with pytest.raises(ValueError, match=match) as got:
        fast.advance_cycle(valves, torque)
    assert str(got.value) == str(want.value)
    assert fast.state is before and fast.state == ref.state
    ref.advance_cycle((0, 0, 0, 0), 0.0)  # and both go on from there alike
    fast.advance_cycle((0, 0, 0, 0), 0.0)
    assert fast.state == ref.state


def test_switched_off_runs_interpreted(monkeypatch) -> None:
    scenario, _ = load("wet_asphalt_50_laden")
    ref, _ = simulators(monkeypatch, scenario)  # leaves the switch on
    monkeypatch.setenv(compiled.ENV_SWITCH, "0")
    assert not compiled.available()
    sim = PlantSimulator(
        ref.params,
        {"road": {"surface": "wet_asphalt"}, "duration_s": 5, "initial_speed_kmh": 50},
        0.6,
    )
    assert not sim.compiled
    sim.advance_cycle((1, 1, 1, 1), 0.0)
    assert sim.state.t_s == pytest.approx(0.01)


def test_a_command_can_prefer_interpreted_and_the_switch_wins(monkeypatch) -> None:
    scenario, _ = load("wet_asphalt_50_laden")
    values = node_parameters(scenario, "proposed", "lockstep")["plant"]
    monkeypatch.delenv(compiled.ENV_SWITCH, raising=False)
    with compiled.preferred(False):
        assert not plant_from_parameters(values).sim.compiled
        monkeypatch.setenv(compiled.ENV_SWITCH, "1")  # the variable says otherwise: it wins
        assert plant_from_parameters(values).sim.compiled
        monkeypatch.delenv(compiled.ENV_SWITCH)
    assert plant_from_parameters(values).sim.compiled  # restored after the block


def test_one_short_run_prefers_interpreted_unless_it_is_loaded(monkeypatch) -> None:
    from ebus_sim.cli import build_parser
    from ebus_sim.commands.run import _compiled_pays

    assert compiled.loaded()  # this test process loaded it (tests/conftest.py)
    assert compiled.one_run_prefers_compiled(4.0)  # paid already: use it
    monkeypatch.setattr(compiled, "loaded", lambda: False)
    assert not compiled.one_run_prefers_compiled(12.0)  # 1200 cycles: less than its load
    assert compiled.one_run_prefers_compiled(compiled.BREAK_EVEN_CYCLES * 0.01)
    run = build_parser().parse_args
    assert not _compiled_pays(run(["run", "wet_asphalt_50_laden"]))  # duration 10 s
    assert _compiled_pays(run(["run", "ice_50_laden"]))  # 36 s
    assert _compiled_pays(run(["run", "wet_asphalt_50_laden", "--processes"]))
    assert _compiled_pays(run(["run", "wet_asphalt_50_laden", "--mode", "realtime"]))


def test_the_cache_key_covers_every_compiled_source() -> None:
    """numba keys its on-disk cache by the entry's code and closure, not by its callees': the
    entry's closure is the hash of every source a compiled function comes from, so a change in
    any of them recompiles, and a stale cache is never loaded."""
    entry = compiled.compiled_cycle()
    assert entry.py_func.__closure__[0].cell_contents == compiled.SOURCE_HASH
    hashed = {m.__name__ for m in compiled.hashed_modules()}
    sources = {f.__module__ for f in compiled._COMPILED}
    assert "ebus_plant.cycle" in sources and "ebus_plant.tyre" in sources
    assert sources <= hashed, sources - hashed
