"""The MCU outside ROS (ebus_mcu.bench) on a python-can virtual bus, task by task."""

from __future__ import annotations

import os

import can
import pytest

from ebus_mcu.app import McuIoInputs
from ebus_mcu.bench import BenchMcu
from ebus_mcu.mcu import default_params_path, load_mcu_params, zero_torque_deadline_s
from ebus_msgs_py.can import pack_can_frame, unpack_can_frames
from ebus_msgs_py.canbus import CanReceiver, CanTransmitter
from ebus_msgs_py.topics import CYCLE_NS, CYCLE_S

P = load_mcu_params(default_params_path())
BMS = {
    "BmsFault": 0,
    "SOC": 60.0,
    "PackVoltage": 650.0,
    "PackCurrent": 0.0,
    "MaxChargePower": 400.0,
    "MaxDischargePower": 400.0,
}
BCU_STATUS = dict.fromkeys(
    ("AbsActiveFL", "AbsActiveFR", "AbsActiveRL", "AbsActiveRR", "FallbackActive", "FaultMcu"),
    0,
) | {"FaultVcu": 0, "FaultSensorMask": 0, "Strategy": 0, "VehicleRefSpeed": 40.0}


@pytest.fixture
def bus_pair():
    channel = f"bench_{os.getpid()}"
    a = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    b = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        yield a, b
    finally:
        a.shutdown()
        b.shutdown()


def send(bus, data: bytes) -> None:
    for frame_id, d in unpack_can_frames(data):
        bus.send(can.Message(arbitration_id=frame_id, data=d, is_extended_id=False))


def test_bench_mcu_on_a_bus(bus_pair):
    mcu_bus, bench = bus_pair
    outputs = []
    mcu = BenchMcu(P, mcu_bus, lambda: McuIoInputs(80.0, 0.0), outputs.append)
    bcu_tx, bms_tx = CanTransmitter("BCU"), CanTransmitter("BMS")
    bcu_rx = CanReceiver("BCU")
    req = {"AbsActive": 1, "RequestMode": 2, "TorqueRequest": -1800.0, "Strategy": 0}
    for n in range(10):
        send(bench, bcu_tx.cycle(n, {"BCU_MotorTorqueRequest": req, "BCU_Status": BCU_STATUS}))
        send(bench, bms_tx.cycle(n, {"BMS_Status": BMS}))
        mcu.cycle(n * CYCLE_NS)
        while (m := bench.recv(timeout=0.0)) is not None:
            bcu_rx.receive(pack_can_frame(m.arbitration_id, bytes(m.data)), n * CYCLE_NS)
    assert outputs[-1].torque_cmd_nm == -1800.0
    status = bcu_rx["MCU_Status"]
    assert status.valid
    assert status.values["FaultFlags"] == 0
    assert status.values["AvailRegenTorque"] == P.max_torque_nm
    # the BCU falls silent: zero within the documented deadline on the MCU's own clock
    last = 9
    n = 10
    while outputs[-1].torque_cmd_nm != 0.0:
        send(bench, bms_tx.cycle(n, {"BMS_Status": BMS}))
        mcu.cycle(n * CYCLE_NS)
        n += 1
        assert n < 50
    assert (n - 1 - last) * CYCLE_S <= zero_torque_deadline_s(P) + 1e-9


def test_bench_mcu_without_io_sends_nothing(bus_pair):
    mcu_bus, bench = bus_pair
    outputs = []
    mcu = BenchMcu(P, mcu_bus, lambda: None, outputs.append)
    mcu.cycle(0)
    assert outputs[-1].torque_cmd_nm == 0.0
    assert bench.recv(timeout=0.0) is None
