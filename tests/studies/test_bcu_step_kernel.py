"""The BCU's step as one kernel (ebus_bcu/bcu.py `bcu_cycle`): compiled and interpreted give the
same rows bit for bit over the state and input rows of recorded runs (every strategy; a sensor
fault, a modulator fault, split mu with steering, an MCU fault, a surface transition, a long
stop on snow), the record API gives what the rows hold, and the compiled kernel's cache key
covers every source a compiled function comes from."""

from __future__ import annotations

import numpy as np
import pytest

from ebus_bcu import bcu, rows
from ebus_bcu.params import BcuParams
from ebus_bcu.records import BcuOutputs, BcuState
from ebus_bcu.rows import params_view
from ebus_msgs_py import kernels
from ebus_msgs_py import rows as rows_module
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch

RUNS = (
    ("r13_warning_sensor_wet_50_laden", "proposed_plus"),
    ("r13_warning_modulator_wet_50_laden", "proposed"),
    ("split_mu_50_laden_steer", "friction_only"),
    ("mcu_fault_wet_50_laden", "no_abs"),
    ("transition_high_low_50_laden", "regen_only"),
    ("snow_80_laden", "proposed_plus"),
)

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not importable")


def _recorded(monkeypatch, scenario: str, strategy: str) -> list[tuple]:
    """(state row, input row, params) of every BCU cycle of a batch run, interpreted."""
    calls: list[tuple] = []
    real = bcu.KERNEL.fn  # what the app runs interpreted (ebus_msgs_py.rows.StepRows)
    p_of = {}

    def recording(x, u, pk, y, out):
        calls.append((list(x), list(u), p_of["p"]))
        return real(x, u, pk, y, out)

    def view(p, compiled):  # the app builds its parameters' view once: the run's parameters
        if isinstance(p, BcuParams):
            p_of["p"] = p
        return params_view(p, compiled)

    with monkeypatch.context() as m:
        m.setenv(kernels.ENV_SWITCH, "0")
        m.setattr(bcu.KERNEL, "fn", recording)
        m.setattr(rows_module, "params_view", view)
        sc, _ = load(scenario)
        run_batch(sc, strategy)
    return calls


@pytest.mark.parametrize(("scenario", "strategy"), RUNS)
def test_compiled_and_interpreted_rows_are_the_same_bit_for_bit(
    monkeypatch, scenario, strategy
) -> None:
    calls = _recorded(monkeypatch, scenario, strategy)
    assert len(calls) > 300
    lamps, abs_cycles = set(), 0
    for x, u, p in calls:
        y, out = [0.0] * rows.STATE_SIZE, [0.0] * rows.OUTPUT_SIZE
        bcu.bcu_cycle(x, u, params_view(p, False), y, out)
        yc, outc = np.empty(rows.STATE_SIZE), np.empty(rows.OUTPUT_SIZE)
        bcu.KERNEL.call(np.array(x), np.array(u), params_view(p, True), yc, outc)
        assert np.array(y).tobytes() == yc.tobytes(), (scenario, u[rows.U_T])
        assert np.array(out).tobytes() == outc.tobytes(), (scenario, u[rows.U_T])
        lamps.add(out[rows.O_LAMP])
        abs_cycles += any(out[rows.O_ABS_ACTIVE + i] for i in range(4))
    if strategy != "no_abs":
        assert abs_cycles > 10  # the anti-lock branches ran
    if scenario.startswith("r13_warning"):
        assert lamps == {0.0, 1.0}  # the lamp went out after the self-check and lit on the fault


def test_the_record_step_is_the_rows(monkeypatch) -> None:
    calls = _recorded(monkeypatch, *RUNS[0])
    for x, u, p in calls[::50]:
        y, out = [0.0] * rows.STATE_SIZE, [0.0] * rows.OUTPUT_SIZE
        bcu.bcu_cycle(x, u, params_view(p, False), y, out)
        with monkeypatch.context() as m:
            m.setenv(kernels.ENV_SWITCH, "0")
            state, outputs = bcu.step(
                rows.from_row(BcuState, x), rows.from_row(bcu.BcuInputs, u), p
            )
        assert state == rows.from_row(BcuState, y)
        assert outputs == rows.from_row(BcuOutputs, out)


def test_the_cache_key_covers_every_compiled_source() -> None:
    entry = bcu.KERNEL.dispatcher()
    assert entry.py_func.__closure__[0].cell_contents == bcu.KERNEL.source_hash
    hashed = {m.__name__ for m in bcu.KERNEL.hashed_modules}
    sources = {f.__module__ for f in bcu.KERNEL.memo}
    assert {
        "ebus_bcu.bcu",
        "ebus_bcu.stages.estimate",
        "ebus_bcu.stages.supervise",
        "ebus_bcu.stages.actuate",
        "ebus_bcu.stages.warning",
        "ebus_bcu.pressure",
        "ebus_bcu.laws.estimation",
        "ebus_bcu.strategies.proposed",
        "ebus_bcu.strategies.regen_only",
    } <= sources
    assert sources <= hashed, sources - hashed
