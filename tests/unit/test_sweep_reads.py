"""Which BCU parameters each strategy reads (`ebus_sim.studies.sweep.reads`, the sweep warns):
derived from the strategies' source, checked here against the running BCU: every parameter a
strategy's code reads while it brakes is among the derived ones, and the parameters a strategy
is said to ignore, all changed at once, leave its stop exactly as it was."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from ebus_bcu import strategies
from ebus_bcu.params import BcuParams, load_bcu_params
from ebus_msgs_py import kernels
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch
from ebus_sim.studies.sweep.reads import (
    common_reads,
    ignores,
    reads_in_effect,
    strategy_parameters,
    strategy_reads,
)

#: ABS on a uniform road, a fallback to friction_only mid-stop, split mu (the axle regulation)
SCENARIOS = ("wet_asphalt_50_laden", "mcu_fault_wet_50_laden", "split_mu_50_laden")
#: what a changed slip target changes in every run: the target itself and the metric against it
TARGET_ONLY = ("lambda_star", "parameters")


class _ReadingParams:
    """The BCU's parameters (or the kernels' view of them), noting every field read through it
    (a property is evaluated through it, so ``lambda_star`` notes ``slip_target``)."""

    def __init__(self, real: Any, reads: set[str]) -> None:
        self._real, self._reads = real, reads

    def __getattr__(self, name: str) -> Any:
        prop = getattr(BcuParams, name, None)
        if isinstance(prop, property):
            return prop.fget(self)
        self._reads.add(name)
        return getattr(self._real, name)


def _reading_row(row_function: Any, reads: set[str]) -> Any:
    """A unit's row function that sees `_ReadingParams` (the step runs it interpreted)."""

    def reading(y, at, est, sup, u, p, cmd):
        return row_function(y, at, est, sup, u, _ReadingParams(p, reads), cmd)

    return reading


def test_what_the_running_strategies_read_is_what_the_source_says(monkeypatch) -> None:
    derived = {s: strategy_reads(s) for s in strategies.STRATEGIES}  # before the units change
    recorded: dict[str, set[str]] = {s: set() for s in strategies.STRATEGIES}
    # the step dispatches on the strategy's code to each unit's row function (strategy_row),
    # looked up by name when the kernel runs interpreted
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    for name in strategies.STRATEGIES:
        row_function = getattr(strategies, f"{name}_row")
        monkeypatch.setattr(strategies, f"{name}_row", _reading_row(row_function, recorded[name]))
    for scenario in SCENARIOS:
        sc, _ = load(scenario)
        for strategy in strategies.STRATEGIES:
            run_batch(sc, strategy)
    for strategy, reads in recorded.items():
        assert reads <= derived[strategy], (strategy, reads - derived[strategy])
    # the runs reached the strategies' own code, not only their defaults
    assert {"rb_release_slip", "rb_pulse_inflate_s"} <= recorded["friction_only"]
    assert {"abs_entry_slip", "steady_torque_tau_s"} <= recorded["proposed"]
    assert {"slip_target", "pid_kp_nm"} <= recorded["regen_only"]


def test_the_target_slip_is_ignored_by_friction_only_and_no_abs_only() -> None:
    assert ignores("friction_only", "bcu.slip_target")
    assert ignores("no_abs", "bcu.slip_target")
    for user in ("proposed", "proposed_plus", "regen_only"):  # (the estimate's T_dyna or a PID)
        assert "slip_target" in reads_in_effect(user) and not ignores(user, "bcu.slip_target")
    # what every strategy's stages read is no strategy's own; other nodes' keys never are
    assert "wheel_radius_m" in common_reads() and not ignores("no_abs", "bcu.wheel_radius_m")
    assert not ignores("friction_only", "plant.sensor.accel_bias_mps2")
    assert "rb_release_slip" in strategy_parameters()
    assert not ignores("proposed", "bcu.rb_release_slip")  # its fallback's


def _other_value(f: dataclasses.Field, v: Any) -> Any:
    """A value of field ``f`` in its range that differs from ``v``."""
    md = f.metadata
    if md.get("choices"):
        return next(c for c in md["choices"] if c != v)
    if isinstance(v, bool):
        return not v
    lo = -math.inf if md.get("lo") is None else md["lo"]
    hi = math.inf if md.get("hi") is None else md["hi"]
    steps = (v + 1, v - 1) if isinstance(v, int) else (v * 1.3 + 0.01, v * 0.7)
    for cand in (*steps, (v + hi) / 2, (v + lo) / 2):
        if lo <= cand <= hi and cand != v:
            return cand
    raise AssertionError(f"no other value for bcu.{f.name} = {v!r} in [{lo}, {hi}]")


def _ignored_changed(strategy: str) -> dict[str, Any]:
    nominal = load_bcu_params()
    fields = {f.name: f for f in dataclasses.fields(BcuParams)}
    return {
        n: _other_value(fields[n], getattr(nominal, n))
        for n in sorted(strategy_parameters() - reads_in_effect(strategy))
    }


def _same_stop(a: Any, b: Any) -> list[str]:
    """The series and metrics in which two runs differ (the target slip itself left out)."""
    diff = []
    for k, va in vars(a.series).items():
        if k in TARGET_ONLY:
            continue
        vb = getattr(b.series, k)
        same = np.array_equal(va, vb) if isinstance(va, np.ndarray) else va == vb
        if not same:
            diff.append(k)
    for k, va in a.metrics.items():
        if k not in TARGET_ONLY and not k.startswith("slip_target_rms") and b.metrics.get(k) != va:
            diff.append(f"metric {k}")
    return diff


@pytest.mark.parametrize("strategy", ["proposed", "friction_only", "no_abs", "proposed_plus"])
def test_the_parameters_a_strategy_ignores_change_nothing_of_its_stop(strategy) -> None:
    changed = _ignored_changed(strategy)
    assert changed
    for scenario in SCENARIOS:
        sc, _ = load(scenario)
        base = run_batch(sc, strategy)
        other = run_batch(sc, strategy, overrides={"bcu": changed})
        assert _same_stop(base, other) == [], (strategy, scenario, changed)


def test_a_parameter_a_strategy_uses_changes_its_stop() -> None:
    """The comparison above can fail: the target slip moves a proposed stop."""
    sc, _ = load("wet_asphalt_50_laden")
    base = run_batch(sc, "proposed")
    other = run_batch(sc, "proposed", overrides={"bcu": {"slip_target": 0.16}})
    assert "vx_mps" in _same_stop(base, other)
