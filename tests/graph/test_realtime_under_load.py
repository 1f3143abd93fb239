"""Realtime under load (issue 16 item 5): with every core kept busy by other processes, a
realtime run still stops the bus within 5 % of the lockstep distance, counts its deadline
misses on /diagnostics and says so in the run summary.

The load is one spinning process per core (helpers.load), bounded in time. On this 2-core
machine the single-process graph then gets about two thirds of a core where it needs about
three quarters to keep real time: ECU timers slip by tens of ms and the rig (the plant) misses
slots. Before the rig held its steps for the ECUs' answers (ebus_plant.plant_node, `_on_timer`)
two thirds of its steps used the commands of the sample before, and wet stops took 22.7-23.9 m
against 20.85 m in lockstep (+9 to +15 %); held, the loaded runs measured 20.8-21.0 m.

A realtime stop is not reproducible: with the valves' hold band, stops of one configuration
spread by about +-5 % (tests/graph/test_can_bridge_hil_step.py measures it), so the distance is
the median of RUNS loaded stops, each with the bound on its wheel lock; the first run's
diagnostics and summary are checked in full.
"""

from __future__ import annotations

import re
import statistics

import pytest

from ebus_msgs_py.topics import DIAGNOSTICS
from ebus_sim.commands.run import summary
from ebus_sim.engines.runner import run_scenario
from ebus_sim.recording.reader import iter_messages
from helpers.load import busy_cores

#: wall-clock timing is what these compare: run alone (scripts/test.sh, after the parallel part)
pytestmark = pytest.mark.serial

SCENARIO = "wet_asphalt_50_laden"
DISTANCE_REL = 0.05  # the bound, on the median of RUNS stops
RUNS = 3


def last_values_per_node(path) -> dict[str, dict[str, str]]:
    """Each node's last /diagnostics key-values, read here independently of ebus_sim's parser."""
    last = {}
    for m in iter_messages(path, [DIAGNOSTICS.name]):
        for st in m.decoded.status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return last


@pytest.fixture(scope="module")
def lockstep():
    return run_scenario(SCENARIO, "proposed")


def test_realtime_run_with_every_core_busy_stops_like_lockstep(lockstep, tmp_path):
    out = tmp_path / "loaded.mcap"
    runs = []
    with busy_cores(max_s=240.0) as load:
        for i in range(RUNS):
            kw = {"out": out} if i == 0 else {}
            runs.append(run_scenario(SCENARIO, "proposed", mode="realtime", **kw))
    assert load.outlived, "a spinner ended before the runs: they were not fully under load"
    assert len(load.iterations) == len(load.processes) and min(load.iterations) > 0

    for r in runs:
        assert r.metrics["stopped"]
        assert r.metrics["wheel_lock_s"] <= 0.1, r.metrics["wheel_lock_s"]
    ds = [r.metrics["stopping_distance_m"] for r in runs]
    ref = lockstep.metrics["stopping_distance_m"]
    assert statistics.median(ds) == pytest.approx(ref, rel=DISTANCE_REL), (ds, ref)
    o = runs[0]

    # the deadline misses are on /diagnostics: the rig's and each ECU's counters
    recorded = last_values_per_node(out)
    assert {"plant", "bcu", "mcu", "vcu"} <= set(recorded)
    for node, values in o.timing.items():
        for key, n in values.items():
            assert int(recorded[node][key]) == n, (node, key)
    rig = o.timing["plant"]
    assert set(rig) == {
        "deadline_misses",
        "answer_waits.bcu",
        "answer_waits.mcu",
        "answer_misses.bcu",
        "answer_misses.mcu",
    }
    for ecu in ("bcu", "mcu", "vcu"):
        assert "deadline_misses" in o.timing[ecu]
    # the load bit: with every core busy the rig cannot keep real time, and says so
    assert rig["deadline_misses"] > 0
    assert o.real_time_factor < 1.0
    # ... and used no stale commands: a late answer holds the step (since the ECUs' steps are
    # compiled a loaded run may see none late; the hold itself is tested on its own:
    # tests/node/test_plant_node.py, test_realtime_plant_holds_its_step_for_late_answers)
    assert rig["answer_misses.bcu"] + rig["answer_misses.mcu"] <= 0.02 * o.sim_s / 0.01

    # the summary says so, with the recorded numbers
    text = summary(o)
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("realtime"))
    assert f"rig slots missed {rig['deadline_misses']}," in line
    assert f"steps held for answers bcu {rig['answer_waits.bcu']}, " in line
    for ecu in ("bcu", "mcu", "vcu"):
        assert re.search(rf"\b{ecu} {o.timing[ecu]['deadline_misses']}\b", line.split(";")[-1])


def test_lockstep_summary_has_no_realtime_line(lockstep):
    assert lockstep.timing == {}
    assert "realtime " not in summary(lockstep)
