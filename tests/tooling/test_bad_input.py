"""Bad input everywhere (issue 16 item 4).

On the wires: a NaN or infinite value on every input topic of every node, published by a test
with a raw publisher (CDR bytes), is rejected, counted and announced on /diagnostics, and never
reaches a model (the node keeps its last good input). In files and options: non-finite numbers
in a scenario, a parameter file, ``--param`` and a sweep spec are refused as "not a finite
number", naming the file (or option) and the field; a scenario that is not UTF-8 names its file.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu

from ebus_msgs_py.io import joint_state
from ebus_msgs_py.topics import (
    DIAGNOSTICS,
    DRIVER_CHANNELS,
    IO_BRAKE_PRESSURE,
    IO_IMU,
    IO_MOTOR,
    IO_PEDAL,
    IO_WHEEL_SPEED,
    MOTOR_CHANNEL,
    PRESSURE_CHANNELS,
    WHEELS,
)
from helpers.frames import (
    bcu_frames,
    bcu_status,
    bms_status,
    brake_demand,
    mcu_status,
    regen_allowance,
    vcu_frames,
)

NAN, INF = math.nan, math.inf


class RawPublisher:
    """Publishes what it is given as CDR bytes (rclpy takes bytes on any publisher)."""

    def __init__(self, pub) -> None:
        self.pub, self.sent = pub, 0

    def publish(self, msg) -> None:
        self.pub.publish(serialize_message(msg))
        self.sent += 1


def all_finite(obj) -> bool:
    """Every float in a (nested) dataclass or tuple is finite."""
    if dataclasses.is_dataclass(obj):
        return all(all_finite(getattr(obj, f.name)) for f in dataclasses.fields(obj))
    if isinstance(obj, tuple | list):
        return all(all_finite(v) for v in obj)
    return not isinstance(obj, float) or math.isfinite(obj)


# --- the ECU nodes ------------------------------------------------------------------------------


def bcu_io(t_ns: int, bad: str | None, value: float) -> dict:
    wheel = [12.0 / 0.48] * 4
    pressures = [3e5, 3e5, 2e5, 2e5, 4e5]
    imu = Imu()
    imu.linear_acceleration.x, imu.angular_velocity.z = -4.0, 0.0
    if bad == IO_WHEEL_SPEED.name:
        wheel[2] = value
    if bad == IO_BRAKE_PRESSURE.name:
        pressures[4] = value
    if bad == IO_IMU.name:
        imu.angular_velocity.z = value
    return {
        IO_WHEEL_SPEED: joint_state(t_ns, WHEELS, velocity=wheel),
        IO_BRAKE_PRESSURE: joint_state(t_ns, PRESSURE_CHANNELS, effort=pressures),
        IO_IMU: imu,
    }


def mcu_io(t_ns: int, bad: str | None, value: float) -> dict:
    speed, torque = (value, -300.0) if bad == "velocity" else (60.0, value if bad else -300.0)
    return {IO_MOTOR: joint_state(t_ns, MOTOR_CHANNEL, velocity=[speed], effort=[torque])}


def vcu_io(t_ns: int, bad: str | None, value: float) -> dict:
    pedal = value if bad else 0.5
    return {IO_PEDAL: joint_state(t_ns, DRIVER_CHANNELS, position=[pedal, 0.0])}


ECUS = {
    "bcu": (
        "ebus_bcu.bcu_node:BcuNode",
        bcu_io,
        {
            "MCU": {"MCU_Status": mcu_status(-600, 1500, 2500, 2500)},
            "VCU": vcu_frames(brake_demand(4.0, 50.0), regen_allowance(2500, 250)),
        },
    ),
    "mcu": (
        "ebus_mcu.mcu_node:McuNode",
        mcu_io,
        {"BCU": bcu_frames(-300.0, bcu_status(30.0)), "BMS": {"BMS_Status": bms_status()}},
    ),
    "vcu": ("ebus_vcu.vcu_node:VcuNode", vcu_io, {"BMS": {"BMS_Status": bms_status()}}),
}

CASES = [
    ("bcu", IO_WHEEL_SPEED.name, NAN),
    ("bcu", IO_BRAKE_PRESSURE.name, INF),
    ("bcu", IO_IMU.name, -INF),
    ("mcu", "velocity", NAN),
    ("mcu", "effort", INF),
    ("vcu", IO_PEDAL.name, NAN),
]


def node_class(path: str):
    import importlib

    module, name = path.split(":")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize(("ecu", "bad", "value"), CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_ecu_rejects_a_non_finite_input_counts_and_announces_it(
    ros_context, ecu_lockstep, spin, ecu, bad, value
):
    cls_path, io_of, frames = ECUS[ecu]
    node = node_class(cls_path)(context=ros_context)
    h = ecu_lockstep(node, ecu)
    topic = next(iter(io_of(0, None, 0.0))) if ecu != "bcu" else None
    bad_topic = topic.name if topic is not None else bad
    h._pubs[bad_topic] = RawPublisher(h._pubs[bad_topic])  # the bad line sends raw CDR bytes
    seen = []  # every io input the application was called with
    app_cycle = node.runtime.app.cycle

    def recording_cycle(n, t_ns, inputs, rx):
        seen.append(inputs)
        return app_cycle(n, t_ns, inputs, rx)

    node.runtime.app.cycle = recording_cycle
    diags = []
    h.driver.create_subscription(
        DIAGNOSTICS.msg_class, DIAGNOSTICS.relative, diags.append, DIAGNOSTICS.qos_profile
    )
    for n in range(4):
        h.cycle(io_of(h.t_ns, bad if n == 2 else None, value), frames)
    assert h._pubs[bad_topic].sent == 4  # the raw line did carry every cycle
    assert node.counters["rejected_inputs"] == 1
    assert len(seen) == 4 and all(all_finite(s) for s in seen)  # never reached the model
    assert seen[2] == seen[1]  # the last good input stood in for the bad one

    def announced():
        for arr in diags:
            for st in arr.status:
                kv = {k.key: k.value for k in st.values}
                if st.name == node.get_name() and kv.get("rejected_inputs") == "1":
                    return st
        return None

    assert spin(h.executor, lambda: announced() is not None, 10.0), [
        s.message for a in diags for s in a.status
    ]
    st = announced()
    assert st.level == b"\x01"  # WARN
    assert bad_topic in st.message and "non-finite" in st.message


# --- the plant node -----------------------------------------------------------------------------


def test_plant_rejects_non_finite_commands_counts_and_announces_them(ros_context, executor, spin):
    from rclpy.node import Node

    from ebus_msgs_py.io import stamp_to_ns
    from ebus_msgs_py.topics import (
        CAN_BCU,
        CAN_MCU,
        CAN_VCU,
        IO_MOTOR_TORQUE_CMD,
        IO_VALVE_CMD,
    )
    from ebus_plant.plant_node import PlantNode
    from helpers.params import plant_overrides

    fake = Node("fake_ecus_bad_input", context=ros_context)
    pubs = {
        t.name: fake.create_publisher(t.msg_class, t.relative, t.qos_profile)
        for t in (CAN_BCU, CAN_MCU, CAN_VCU)
    }
    raw = {
        t.name: RawPublisher(fake.create_publisher(t.msg_class, t.relative, t.qos_profile))
        for t in (IO_VALVE_CMD, IO_MOTOR_TORQUE_CMD)
    }
    diags = []
    fake.create_subscription(
        DIAGNOSTICS.msg_class, DIAGNOSTICS.relative, diags.append, DIAGNOSTICS.qos_profile
    )

    def answer(msg):
        t_ns = stamp_to_ns(msg.header.stamp)
        n = t_ns // 10_000_000
        valves = [1.0, 1.0, NAN if n == 5 else 1.0, 1.0]
        torque = INF if n == 7 else -200.0
        raw[IO_VALVE_CMD.name].publish(joint_state(t_ns, WHEELS, position=valves))
        raw[IO_MOTOR_TORQUE_CMD.name].publish(joint_state(t_ns, MOTOR_CHANNEL, effort=[torque]))
        for t in (CAN_BCU, CAN_MCU, CAN_VCU):
            pubs[t.name].publish(t.msg_class())

    fake.create_subscription(
        IO_WHEEL_SPEED.msg_class, IO_WHEEL_SPEED.relative, answer, IO_WHEEL_SPEED.qos_profile
    )
    executor.add_node(fake)
    plant = PlantNode(context=ros_context, parameter_overrides=plant_overrides(duration_s=0.2))
    executor.add_node(plant)
    assert spin(executor, lambda: plant.done, 20.0), plant.waiting_for()
    assert plant.rejected_inputs == 2
    truth = plant.sim.truth()
    assert all(math.isfinite(x) for x in (truth.vx_mps, *truth.wheel_speed_rad_s))
    assert all(math.isfinite(x) for x in truth.chamber_pressure_pa)
    assert spin(executor, lambda: len(diags) >= 2, 10.0)
    last = diags[-1].status[0]
    assert last.name == "plant" and last.level == b"\x01"
    assert {k.key: k.value for k in last.values}["rejected_inputs"] == "2"
    assert IO_MOTOR_TORQUE_CMD.name in last.message and "inf" in last.message


# --- files and options --------------------------------------------------------------------------


def ebus(*args: str) -> tuple[int, str]:
    """``ebus ARGS`` in process: (exit status, stderr)."""
    import contextlib
    import io

    from ebus_sim.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, err.getvalue()


def shipped_scenario() -> dict:
    from ebus_sim.config.scenario import load

    return yaml.safe_load(load("wet_asphalt_50_laden")[1])


@pytest.mark.parametrize(
    ("path", "value"),
    [
        (("initial_speed_kmh",), ".nan"),
        (("driver", "pedal"), ".inf"),
        (("duration_s",), "-.inf"),
    ],
)
def test_scenario_with_a_non_finite_number_is_refused_by_name(tmp_path, path, value):
    doc = shipped_scenario()
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = "__X__"
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(doc).replace("__X__", value).replace("'", ""), encoding="utf-8")
    code, err = ebus("run", str(f), "--engine", "batch")
    assert code == 2
    assert f"{f}: {'.'.join(path)}: " in err and "is not a finite number" in err
    assert "Traceback" not in err


def test_scenario_file_not_utf8_names_the_file(tmp_path):
    f = tmp_path / "latin1.yaml"
    f.write_bytes("name: stra\xdfe\n".encode("latin-1"))
    code, err = ebus("run", str(f), "--engine", "batch")
    assert code == 2
    assert f"{f}: not UTF-8 text (byte 0xdf at offset 10)" in err


@pytest.mark.parametrize("value", ["yes", "2", "true", " 1"])
def test_a_bad_compiled_switch_is_refused_naming_it(monkeypatch, value):
    monkeypatch.setenv("EBUS_COMPILED", value)
    code, err = ebus("run", "wet_asphalt_50_laden", "--engine", "batch")
    assert code == 2
    assert err.strip() == (
        f"ebus run: error: EBUS_COMPILED={value!r}: use 0 (kernels interpreted) or 1 (compiled), "
        "or leave it unset"
    )


@pytest.mark.parametrize("text", ["nan", ".nan", "inf", "-.inf", "Infinity"])
def test_param_option_non_finite_is_refused(text):
    code, err = ebus(
        "run", "wet_asphalt_50_laden", "--engine", "batch", "--param", f"bcu.k_1_s={text}"
    )
    assert code == 2
    assert f"--param 'bcu.k_1_s={text}'" in err and "not a finite number" in err


def test_parameter_file_non_finite_is_refused_naming_file_and_field(tmp_path):
    from ebus_bcu.params import default_params_path, load_bcu_params
    from ebus_msgs_py.params import ParameterError

    text = Path(default_params_path()).read_text(encoding="utf-8")
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip().startswith("slip_target:"))
    indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
    lines[i] = f"{indent}slip_target: .nan"
    f = tmp_path / "bcu.yaml"
    f.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ParameterError, match=rf"{f}: bcu\.slip_target = nan: not a finite number"):
        load_bcu_params(f)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("grid:\n  bcu.slip_target: [0.1, .nan]\n", "grid.bcu.slip_target[1] = nan"),
        ("grid:\n  scenario.initial_speed_kmh: [40, .inf]\n", "initial_speed_kmh[1] = inf"),
        (
            "random:\n  samples: 2\n  seed: 1\n  params:\n"
            "    bcu.valve_exhaust_tau_s: {uniform: [0.07, .inf]}\n",
            "random.params.bcu.valve_exhaust_tau_s.uniform.1: inf",
        ),
    ],
)
def test_sweep_spec_non_finite_is_refused_before_any_point_runs(tmp_path, spec, message):
    f = tmp_path / "spec.yaml"
    f.write_text("scenarios: [wet_asphalt_50_laden]\n" + spec, encoding="utf-8")
    out = tmp_path / "out"
    code, err = ebus("sweep", str(f), "--out", str(out))
    assert code == 2
    assert f"{f}: " in err and message in err and "not a finite number" in err
    assert not out.exists()  # refused before anything ran or was written


def test_sweep_checks_every_point_before_the_first_runs(tmp_path):
    out = tmp_path / "out"
    code, err = ebus(
        "sweep", "--scenarios", "wet_asphalt_50_laden", "--param", "bcu.slip_target=0.1,5",
        "--out", str(out),
    )  # fmt: skip
    assert code == 2
    assert "point 1" in err and "bcu.slip_target = 5.0: out of range" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "options",
    [("--engine", "batch"), ("--engine", "graph"), ("--processes",)],
    ids=["batch", "graph-one-process", "processes-lockstep"],
)
def test_a_fault_an_engine_cannot_honour_is_refused(tmp_path, options):
    doc = shipped_scenario()
    doc["faults"] = [{"kind": "node_stop", "node": "mcu", "at_s": 1.0, "kill": True}]
    f = tmp_path / "kill.yaml"
    f.write_text(yaml.safe_dump(doc), encoding="utf-8")
    code, err = ebus("run", str(f), *options)
    assert code == 2
    assert (
        "faults[0]: node_stop kill of mcu needs --engine graph --processes --mode realtime" in err
    )


@pytest.mark.parametrize(
    ("param", "use"),
    [("bcu.strategy=no_abs", "--strategy"), ("vcu.mode=realtime", "--mode")],
)
def test_param_option_the_run_sets_itself_is_refused_naming_the_option(param, use):
    """Before, ``--param bcu.strategy=no_abs`` exited 0 having run ``proposed``."""
    code, err = ebus("run", "wet_asphalt_50_laden", "--engine", "batch", "--param", param)
    assert code == 2
    key = param.split("=")[0]
    assert (
        err == f"ebus run: error: --param {param!r}: {key} is set by the run itself (use {use})\n"
    )


def test_sweep_refuses_the_same_parameters_from_the_same_table(tmp_path):
    from ebus_sim.config.parameters import RUN_SET

    for key, (_, spec_key) in RUN_SET.items():
        code, err = ebus(
            "sweep", "--scenarios", "wet_asphalt_50_laden", "--param", f"{key}=1",
            "--out", str(tmp_path / "out"),
        )  # fmt: skip
        assert code == 2
        assert f"grid.{key}: set by the sweep itself (use {spec_key})" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("value", "given"), [("true", "True"), ('"50"', "'50'")])
def test_param_option_a_boolean_or_a_string_is_not_a_number_before_the_graph_starts(
    tmp_path, value, given
):
    """Before, the graph started and the plant node died in rclpy's parameter type check (a
    traceback); now the override is checked as the node's loader checks it, before anything."""
    metrics = tmp_path / "new" / "m.json"
    param = f"plant.sensor.accel_bias_mps2={value}"
    code, err = ebus("run", "wet_asphalt_50_laden", "--param", param, "--metrics", str(metrics))
    assert code == 2
    assert err == f"ebus run: error: plant.sensor.accel_bias_mps2 = {given}: expected a number\n"
    assert not (tmp_path / "new").exists()
