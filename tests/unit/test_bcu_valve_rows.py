"""The pressure controller on valve-state rows (ebus_bcu/pressure.py): a command written in place
or into another row gives the record's own row (a shortened history leaves no stale slot), a
pulse cut short rewrites the history as the valve acts, and the square in the fill law is the
one Python computes.

Pure-law tests on the rows and the record wrappers, no plant, no compiler."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest

from ebus_bcu import rows
from ebus_bcu.params import load_bcu_params
from ebus_bcu.pressure import (
    VALVE_EXHAUST,
    VALVE_HOLD,
    VALVE_INFLATE,
    command,
    command_row,
    commands_in_transit,
    squared,
)
from ebus_bcu.records import ValveState
from ebus_bcu.rows import VALVE_SIZE, params_view
from ebus_bcu.stages.actuate import ACTUATION_SIZE, Actuation

# four commands in transit and a minimum pulse of five cycles: long histories, pulses cut short
P = replace(
    load_bcu_params(overrides={"strategy": "proposed"}),
    valve_latency_s=0.035,
    valve_min_pulse_s=0.05,
)
STATES = (
    ValveState(VALVE_INFLATE, 0.02, (VALVE_INFLATE, VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST)),
    ValveState(VALVE_EXHAUST, 0.01, (VALVE_EXHAUST, VALVE_HOLD)),
    ValveState(VALVE_HOLD, 1.0, (VALVE_HOLD,) * 7),  # longer than what is in transit: trimmed
    ValveState(),
)


@pytest.mark.parametrize("vs", STATES)
@pytest.mark.parametrize("cmd", [VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE])
def test_a_command_in_place_or_into_another_row_is_the_records_row(vs, cmd) -> None:
    assert commands_in_transit(P) == 4
    expected = rows.to_row(command(vs, cmd, P))
    pv = params_view(P, False)[0]
    row = rows.to_row(vs)
    command_row(row, 0, cmd, pv, row, 0)  # in place
    assert row == expected
    other = [0.0] * (2 * VALVE_SIZE)
    rows.put(other, VALVE_SIZE, vs)
    command_row(rows.to_row(vs), 0, cmd, pv, other, VALVE_SIZE)
    assert other[VALVE_SIZE:] == expected and other[:VALVE_SIZE] == [0.0] * VALVE_SIZE


def test_an_inflate_pulse_cut_short_becomes_the_hold_it_left_in_the_history() -> None:
    """Two cycles into an inflate pulse an exhaust is taken at once; the cut pulse's cycles
    become what the valve did instead: the hold before it (the higher-pressure of hold and
    exhaust)."""
    out = command(STATES[0], VALVE_EXHAUST, P)
    assert out == ValveState(
        VALVE_EXHAUST, P.cycle_s, (VALVE_EXHAUST, VALVE_HOLD, VALVE_HOLD, VALVE_HOLD)
    )
    # inside the pulse a change towards more pressure waits
    out = command(STATES[1], VALVE_INFLATE, P)
    assert out == ValveState(VALVE_EXHAUST, 0.02, (VALVE_EXHAUST, VALVE_EXHAUST, VALVE_HOLD))


def test_the_square_is_pythons_own() -> None:
    rng = random.Random(3)
    for _ in range(10_000):
        q = rng.uniform(0.0, 1.0)
        assert squared(q) == q**2


def test_the_actuation_row_holds_every_field() -> None:
    act = Actuation(
        (1e5, 2e5, 0.0, 8e5), (True, False, False, True), -250.0, (1.0,) * 4, (0.5,) * 4
    )
    assert len(rows.to_row(act)) == ACTUATION_SIZE
    assert rows.from_row(Actuation, rows.to_row(act)) == act
