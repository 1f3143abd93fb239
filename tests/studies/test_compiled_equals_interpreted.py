"""Whole runs with the cycle compiled (``EBUS_COMPILED=1``) and interpreted (``=0``) are the same.

The compiled code is compiled from the very functions the interpreted run executes, so the
metrics (every value, as JSON text: -0.0 differs from 0.0, NaN equals NaN) and the recordings
(message by message, decoded) must be equal, not close. The default suite checks a few runs
with their MCAPs; the long suite (``slow``) every shipped scenario with every strategy.
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from ebus_bcu.strategies import STRATEGIES
from ebus_plant import compiled
from ebus_sim.config.scenario import shipped_scenarios
from ebus_sim.engines.runner import run_scenario
from ebus_sim.recording.reader import read_messages
from helpers.mcap_oracle import plain


def both(monkeypatch, name: str, strategy: str, tmp_path=None) -> dict[str, Any]:
    """switch -> the batch run's outcome with the cycle interpreted ("0") and compiled ("1")."""
    out = {}
    for switch in ("0", "1"):
        monkeypatch.setenv(compiled.ENV_SWITCH, switch)
        path = None if tmp_path is None else tmp_path / f"{switch}.mcap"
        out[switch] = run_scenario(name, strategy, out=path, engine="batch")
    return out


def as_json(metrics: dict) -> str:
    return json.dumps(metrics, sort_keys=True)


@pytest.mark.parametrize(
    ("name", "strategy"),
    [
        ("split_mu_50_laden_steer", "proposed_plus"),  # the lane-keeping driver, a split road
        ("r13_warning_modulator_wet_50_laden", "friction_only"),  # a modulator fault
        ("can_corrupt_wet_50_laden", "proposed"),  # corrupted CAN frames
    ],
)
def test_metrics_and_recording_are_the_same(monkeypatch, tmp_path, name, strategy) -> None:
    runs = both(monkeypatch, name, strategy, tmp_path)
    assert as_json(runs["1"].metrics) == as_json(runs["0"].metrics)
    interpreted, _ = read_messages(tmp_path / "0.mcap")
    fast, _ = read_messages(tmp_path / "1.mcap")
    assert fast.keys() == interpreted.keys()
    assert sum(map(len, fast.values())) > 1000
    for topic, messages in interpreted.items():
        assert len(fast[topic]) == len(messages), topic
        for a, b in zip(messages, fast[topic], strict=True):
            assert b.log_time_ns == a.log_time_ns, topic
            assert plain(b.decoded) == plain(a.decoded), (topic, a.log_time_ns)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_run_has_the_same_metrics(monkeypatch, name, strategy) -> None:
    runs = both(monkeypatch, name, strategy)
    assert as_json(runs["1"].metrics) == as_json(runs["0"].metrics)
