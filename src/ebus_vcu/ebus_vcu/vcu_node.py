"""The VCU node: a thin adapter between ROS and `VcuApp` (pure logic in ebus_vcu.vcu).

Reads /io/pedal (pedal travel, steering angle) and the CAN topics of the senders the VCU
listens to (BMS, BCU, MCU); sends VCU_BrakeDemand (10 ms) and VCU_RegenAllowance (20 ms) on its
CAN topic. Calibration: ebus_abs_ws/params/vcu.yaml (``--params-file``), read-only, with ranges.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter

from ebus_msgs_py.ecu_node import EcuNode
from ebus_msgs_py.io import read_joint
from ebus_msgs_py.topics import DRIVER_CHANNELS, IO_PEDAL
from ebus_vcu.app import VcuApp, VcuIoInputs
from ebus_vcu.vcu import default_params_path, load_vcu_params, parameter_specs


class VcuNode(EcuNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("vcu", "VCU", (IO_PEDAL,), (), **kwargs)
        values = declare_calibration(self, load_vcu_params, default_params_path())
        self.app = VcuApp(load_vcu_params(values))
        self.io: VcuIoInputs | None = None

    def on_input(self, name: str, msg) -> None:
        pedal, steer = read_joint(msg, DRIVER_CHANNELS, "position", name)
        self.io = VcuIoInputs(pedal, steer)

    def compute(self, n: int, t_ns: int):
        if self.io is None:  # realtime start-up, no pedal reading yet: send nothing
            return {}, {}
        _, frames = self.app.cycle(n, t_ns, self.io, self.rx)
        return {}, frames

    def diagnostic_values(self) -> dict[str, float]:
        return super().diagnostic_values() | self.app.counters()


def declare_calibration(node: EcuNode, load, source_tree_file) -> dict:
    """Declare every calibration parameter read-only, with its range and unit.

    Defaults come from the source tree's ebus_abs_ws/params file when it is there; an installed
    package (colcon) has no such file, so there every value must come from --params-file
    (declared typed without a value; a missing one is refused by the loader, naming it).
    """
    specs = parameter_specs()
    ranges = {k: (s["min"], s["max"]) for k, s in specs.items()}
    docs = {k: f"{s['doc']} [{s['unit']}]" for k, s in specs.items()}
    if Path(source_tree_file).is_file():
        return node.declare_calibration(dataclasses.asdict(load(source_tree_file)), ranges, docs)
    values = {}
    for name, (lo, hi) in ranges.items():
        desc = ParameterDescriptor(description=docs[name], read_only=True)
        desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        p = node.declare_parameter(name, Parameter.Type.DOUBLE, desc)
        if p.type_ is not Parameter.Type.NOT_SET:
            values[name] = p.value
    return values


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = VcuNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
