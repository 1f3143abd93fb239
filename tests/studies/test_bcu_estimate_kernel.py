"""The BCU's estimate stage as a kernel (ebus_bcu/stages/estimate.py): compiled and interpreted
give the same rows bit for bit over the BCU inputs of recorded runs (a sensor fault, split mu,
an MCU fault, a surface transition, a long stop on snow), the rows hold the records exactly, and
the compiled kernel's cache key covers every source a compiled function comes from."""

from __future__ import annotations

import numpy as np
import pytest

from ebus_bcu import bcu, rows
from ebus_bcu.records import EstimatorState
from ebus_bcu.stages import estimate as stage
from ebus_msgs_py import kernels
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch

RUNS = (
    ("r13_warning_sensor_wet_50_laden", "proposed_plus"),
    ("split_mu_50_laden", "friction_only"),
    ("mcu_fault_wet_50_laden", "no_abs"),
    ("transition_high_low_50_laden", "regen_only"),
    ("snow_80_laden", "proposed"),
)

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not importable")


def _recorded(monkeypatch, scenario: str, strategy: str) -> list[tuple]:
    """(state, inputs, params) of every estimate call of a batch run."""
    calls: list[tuple] = []
    real = bcu.estimate

    def recording(state, inp, p):
        calls.append((state, inp, p))
        return real(state, inp, p)

    with monkeypatch.context() as m:
        m.setattr(bcu, "estimate", recording)
        sc, _ = load(scenario)
        run_batch(sc, strategy)
    return calls


@pytest.mark.parametrize(("scenario", "strategy"), RUNS)
def test_compiled_and_interpreted_rows_are_the_same_bit_for_bit(
    monkeypatch, scenario, strategy
) -> None:
    calls = _recorded(monkeypatch, scenario, strategy)
    assert len(calls) > 300
    excluded_seen = False
    for state, inp, p in calls:
        x, u = rows.to_row(state), rows.to_row(inp)
        y, out = [0.0] * stage.STATE_SIZE, [0.0] * stage.ESTIMATE_SIZE
        stage.estimate_cycle(x, u, rows.params_view(p, False), y, out)
        yc, outc = np.empty(stage.STATE_SIZE), np.empty(stage.ESTIMATE_SIZE)
        stage.KERNEL.call(np.array(x), np.array(u), rows.params_view(p, True), yc, outc)
        assert np.array(y).tobytes() == yc.tobytes(), (scenario, inp.t_s)
        assert np.array(out).tobytes() == outc.tobytes(), (scenario, inp.t_s)
        excluded_seen |= any(out[stage.E_EXCLUDED + i] for i in range(4))
    if scenario.startswith("r13_warning_sensor"):
        assert excluded_seen  # the faulty sensor was excluded: that branch ran too


def test_the_rows_hold_the_records_exactly(monkeypatch) -> None:
    calls = _recorded(monkeypatch, *RUNS[0])
    for state, inp, p in calls[::7]:
        assert rows.from_row(EstimatorState, rows.to_row(state)) == state
        new_state, _ = stage.estimate(state, inp, p)
        y = rows.to_row(new_state)
        assert repr(rows.from_row(EstimatorState, y)) == repr(new_state)


def test_the_cache_key_covers_every_compiled_source() -> None:
    entry = stage.KERNEL.dispatcher()
    assert entry.py_func.__closure__[0].cell_contents == stage.KERNEL.source_hash
    hashed = {m.__name__ for m in stage.KERNEL.hashed_modules}
    sources = {f.__module__ for f in stage.KERNEL.memo}
    assert {"ebus_bcu.stages.estimate", "ebus_bcu.laws.estimation"} <= sources
    assert sources <= hashed, sources - hashed
