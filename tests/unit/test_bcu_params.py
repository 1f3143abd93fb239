"""BCU parameter file and loader; constants shared with the contract; frame helper ranges."""

from __future__ import annotations

import dataclasses
import re

import pytest
import yaml

from ebus_bcu import pressure
from ebus_bcu.bcu import frame_signals
from ebus_bcu.params import (
    BcuParams,
    ParameterError,
    default_params_path,
    load_bcu_params,
)
from ebus_bcu.records import BcuOutputs
from ebus_bcu.strategies import STRATEGIES, STRATEGY_CODE
from ebus_msgs_py import topics
from ebus_msgs_py.can import matrix

FILE = default_params_path()


def flat() -> dict:
    return dict(yaml.safe_load(FILE.read_text())["bcu"]["ros__parameters"])


def test_file_loads_and_covers_every_field() -> None:
    p = load_bcu_params(FILE)
    assert set(flat()) == {f.name for f in dataclasses.fields(BcuParams)}
    assert p.strategy in STRATEGIES
    assert p.cycle_s == matrix().frame("BCU_MotorTorqueRequest").cycle_time_s


def test_every_leaf_has_a_unit_or_is_a_name_and_a_source_comment() -> None:
    unitless = {"strategy", "fx_estimator", "slip_target", "phase_plane_discrete"}
    suffix = re.compile(
        r"_(m|kg|kg_m2|s|1_s|1_s2|mps|mps2|pa|n|nm|nm_per_pa|nm_per_s|nm_s|cycles|ratio|share|slip)$"
    )
    for line in FILE.read_text().splitlines():
        m = re.match(r"^    (\w+):\s*(\S+)\s*(#.*)?$", line)
        if not m:
            continue
        name, _, comment = m.groups()
        assert comment and len(comment) > 8, f"{name}: no source / 'assumed' comment"
        assert name in unitless or suffix.search(name) or name.endswith("_ratio"), name


def test_ros_and_flat_forms_and_overrides() -> None:
    values = flat()
    a = load_bcu_params({"bcu": {"ros__parameters": values}})
    b = load_bcu_params(values, overrides={"strategy": "no_abs"})
    assert a == load_bcu_params(FILE)
    assert b.strategy == "no_abs"


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"slip_targett": 0.1},
            r"^bcu: unknown parameter\(s\) 'slip_targett' \(did you mean 'slip_target'\?\)$",
        ),
        ({"strategy": "abs_v2"}, r"^bcu\.strategy = 'abs_v2': must be one of proposed, "),
        ({"slip_target": 0.9}, r"^bcu\.slip_target = 0\.9: out of range \[0\.01, 0\.5\] 1$"),
        (
            {"phase_plane_rate_1_s": "fast"},
            r"^bcu\.phase_plane_rate_1_s = 'fast': expected a number",
        ),
        ({"sensor_stuck_cycles": 2.5}, r"^bcu\.sensor_stuck_cycles = 2\.5: expected an integer"),
        ({"phase_plane_discrete": 1}, r"^bcu\.phase_plane_discrete = 1: expected true/false"),
        ({"fx_estimator": "guess"}, r"^bcu\.fx_estimator = 'guess': must be one of torque_bal"),
        (
            {"mass_initial_kg": 30000.0},
            r"^bcu\.mass_initial_kg = 30000\.0: must lie within \[bcu\.mass_min_kg, "
            r"bcu\.mass_max_kg\] = \[11000, 20000\] kg$",
        ),
        ({"wheel_radius_m": 1.5}, r"^bcu\.wheel_radius_m = 1\.5: out of range \[0\.2, 1\] m$"),
    ],
)
def test_bad_values_refused_naming_the_key(change: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        load_bcu_params(flat() | change)


def test_missing_key_refused_naming_it() -> None:
    values = flat()
    del values["wheel_radius_m"]
    with pytest.raises(
        ParameterError,
        match=r"^bcu: missing parameter\(s\) wheel_radius_m \[m\] \(dynamic rolling radius\)$",
    ):
        load_bcu_params(values)


def test_file_errors_name_the_file(tmp_path) -> None:
    path = tmp_path / "bcu.yaml"
    path.write_text(FILE.read_text().replace("slip_target: 0.", "slip_target: 0.9 #"))
    with pytest.raises(ParameterError, match=rf"^{re.escape(str(path))}: bcu\.slip_target = 0\.9"):
        load_bcu_params(path)
    with pytest.raises(ParameterError, match=r"cannot read parameter file .*absent\.yaml"):
        load_bcu_params(tmp_path / "absent.yaml")


def test_constants_agree_with_the_contract() -> None:
    assert (pressure.VALVE_INFLATE, pressure.VALVE_HOLD, pressure.VALVE_EXHAUST) == (
        topics.VALVE_INFLATE,
        topics.VALVE_HOLD,
        topics.VALVE_EXHAUST,
    )
    choices = (
        matrix()
        .db.get_message_by_name("BCU_MotorTorqueRequest")
        .get_signal_by_name("Strategy")
        .choices
    )
    assert {str(v): k for k, v in choices.items()} == STRATEGY_CODE


def test_frame_signals_stay_inside_the_dbc_even_for_wild_outputs() -> None:
    p = load_bcu_params()
    out = BcuOutputs(
        valve_cmd=(1, 0, -1, 1),
        motor_torque_request_nm=-1e5,
        request_mode=2,
        abs_active=(True, False, True, False),
        fallback_active=True,
        fault_mcu=True,
        fault_vcu=False,
        fault_sensor_mask=0b1010,
        strategy="friction_only",
        v_ref_mps=100.0,
        mass_estimate_kg=15000.0,
        slip=(0.0,) * 4,
        wheel_accel_mps2=(0.0,) * 4,
        t_steady_nm=(0.0,) * 4,
        t_dyna_nm=(0.0,) * 4,
        pressure_target_pa=(0.0,) * 4,
    )
    frames = frame_signals(out, p)
    can = matrix()
    for name, values in frames.items():
        data = can.encode(name, values, 0)  # strict: raises on any out-of-range signal
        decoded = can.decode(can.frame(name).frame_id, data)[1]
        if name == "BCU_Status":
            assert decoded["FaultSensorMask"] == 0b1010
            assert decoded["VehicleRefSpeed"] == 150.0
            assert decoded["AbsActiveRL"] == 1 and decoded["AbsActiveRR"] == 0
        else:
            assert decoded["TorqueRequest"] == -4000.0
            assert decoded["AbsActive"] == 1 and decoded["RequestMode"] == 2
