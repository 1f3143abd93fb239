"""The batch engine's MCAP: the recording a lockstep graph run writes, without a ROS graph.

`cycle` is called once per lockstep cycle n (t_n = n * CYCLE_NS) after every ECU computed it,
and writes what the graph's nodes publish in that cycle:

- the plant: /clock, the /io sensor lines, the ground truth (ebus_plant.ros_messages) and the BMS's CAN
  cycle n;
- every ECU (bcu, mcu, vcu, as the graph runner names the nodes): its /io outputs (the node
  class's static ``io_messages``), its CAN cycle n, and (as the node: every DIAG_EVERY_CYCLES
  cycles and when its announcement changes, `EcuRuntime.diagnostics_due`) its
  /diagnostics (ebus_msgs_py.ecu_node.diagnostics_message).

Two ways, one file. `ReferenceBatchRecording` builds the nodes' own message objects and
serialises them with rclpy's serialize_message (no context, no DDS): it is the definition of
what is recorded. `BatchRecording` (what `ebus run --engine batch --out` uses) packs the same
fields' CDR straight from the plant's and the apps' values, with no message object built: the
messages of fixed shape (/clock, /io, /plant: strings and sequence lengths never change) by one
struct prepared once (`recording.cdr.RecordLayout`), the CAN messages by a struct per message
(their length follows the frames sent), /diagnostics (its strings change) field by field
(`cdr.CdrWriter`); a cycle's records go to the writer as one block, so a chunk holds whole
cycles. A test reads both files back equal, message by message, over several scenarios.

Log times are the lockstep recorder's (recording.recorder): the header stamp t_n for stamped
types, k * CYCLE_NS for the k-th message of a CAN topic, which in lockstep is the sender's
cycle k, so t_n again. Channels, schemas, QoS metadata and the ``ebus`` record are written by
the same `McapWriter` calls as the recorder's, with its default chunking.

Not the same as a graph recording: the order of messages of different topics (or of different
nodes on /diagnostics) at one log time, which in the graph is the order DDS delivered them
(`BatchRecording` writes a cycle's fixed-shape messages, then the CAN ones, then /diagnostics);
and the raw CDR bytes (rclpy leaves alignment padding uninitialised; the packed CDR has zeros
there). The node counters a batch run cannot have are fixed at their lockstep values:
``rejected_inputs`` 0 (the batch engine hands the ECUs the plant's values, not messages to
reject; a graph run counts a rejection only for a non-finite value on an /io line),
``deadline_misses`` 0 and ``max_jitter_s`` 0 (no timer in lockstep).
"""

from __future__ import annotations

import math
import operator
import os
import struct
from collections.abc import Callable, Mapping
from typing import Any

from mcap.opcode import Opcode
from rclpy.serialization import serialize_message

from ebus_bcu.bcu_node import BcuNode
from ebus_mcu.mcu_node import McuNode
from ebus_msgs_py.ecu_node import (
    NODE_COUNTERS,
    diagnostics_message,
    node_diagnostic_values,
)
from ebus_msgs_py.io import can_cycle_message
from ebus_msgs_py.topics import (
    CAN_BMS,
    CLOCK,
    DIAGNOSTICS,
    DRIVER_CHANNELS,
    IO_BRAKE_PRESSURE,
    IO_IMU,
    IO_MOTOR,
    IO_MOTOR_TORQUE_CMD,
    IO_PEDAL,
    IO_VALVE_CMD,
    IO_WHEEL_SPEED,
    MOTOR_CHANNEL,
    PLANT_BRAKES,
    PLANT_ODOM,
    PLANT_POWERTRAIN,
    PLANT_TYRES,
    PLANT_WHEELS,
    POWERTRAIN_FIELDS,
    PRESSURE_CHANNELS,
    TOPIC_TABLE,
    WHEELS,
    can_topic_of,
)
from ebus_plant.ros_messages import BODY_FRAME, ROAD_FRAME, io_messages, truth_messages
from ebus_sim.recording.cdr import ENCAPSULATION, CdrWriter, RecordLayout
from ebus_sim.recording.mcap_stream import message_record
from ebus_sim.recording.writer import DEFAULT_CHUNK_SIZE, DEFAULT_MAX_CHUNK_AGE_S, McapWriter
from ebus_vcu.vcu_node import VcuNode

#: The ECU node classes by node name: their ``io_messages`` build the /io outputs.
NODE_CLASSES = {"bcu": BcuNode, "mcu": McuNode, "vcu": VcuNode}
#: A CAN message record's head: the message record's fixed part, the CDR encapsulation, an
#: empty MultiArrayLayout (no dim, data_offset 0) and the data's length; the data follows.
_CAN_HEAD = struct.Struct("<BQHIQQ4sIII")
_CAN_FIXED = _CAN_HEAD.size - 9
_NS_PER_S = 1_000_000_000


class _Recording:
    """What both recordings share: the file, its metadata and channels, the node counters.
    ``chunk_size``, ``max_chunk_age_s``: the writer's (uncompressed bytes, wall seconds; tests
    cut files with small chunks, and test chunking by size alone)."""

    def __init__(
        self,
        path: str | os.PathLike,
        metadata: Mapping[str, Any] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_chunk_age_s: float | None = DEFAULT_MAX_CHUNK_AGE_S,
    ) -> None:
        self.writer = McapWriter(path, chunk_size=chunk_size, max_chunk_age_s=max_chunk_age_s)
        self.writer.add_ebus_metadata(**dict(metadata or {}))
        self.writer.add_table_topics(TOPIC_TABLE)
        self._node_counters = dict.fromkeys(NODE_COUNTERS, 0)

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ReferenceBatchRecording(_Recording):
    """Writes a batch run as the graph's lockstep recorder would (module docstring), with the
    nodes' message builders and rclpy's serialize_message: the reference `BatchRecording` is
    tested against. ``metadata``: the ``ebus`` record (scenario, strategy, parameters,
    version), as the runner hands it to the recorder. Use as a context manager or call
    `close`."""

    def _write(self, name: str, msg: object, t_ns: int) -> None:
        self.writer.write(name, serialize_message(msg), t_ns)

    def cycle(
        self,
        n: int,
        t_ns: int,
        sensors: Any,
        truth: Any,
        bus: Mapping[str, bytes],
        outputs: Mapping[str, Any],
        ecus: Mapping[str, Any],
    ) -> None:
        """Cycle ``n`` at ``t_ns``: the plant's ``sensors`` and ``truth``, every sender's bus
        cycle (``bus``: DBC node -> bytes), each ECU's app ``outputs`` and runtime (``ecus``),
        by node name."""
        for topic, msg in (*io_messages(t_ns, sensors), *truth_messages(t_ns, truth)):
            self._write(topic.name, msg, t_ns)
        self._write(CAN_BMS.name, can_cycle_message(bus["BMS"]), t_ns)
        for name, runtime in ecus.items():
            for topic_name, msg in NODE_CLASSES[name].io_messages(t_ns, outputs[name]).items():
                self._write(topic_name, msg, t_ns)
            can = can_topic_of(runtime.dbc_node).name
            self._write(can, can_cycle_message(bus[runtime.dbc_node]), t_ns)
            if runtime.diagnostics_due(n, t_ns):
                values = node_diagnostic_values(runtime, self._node_counters, 0.0)
                self._write(
                    DIAGNOSTICS.name, diagnostics_message(t_ns, name, runtime, values), t_ns
                )


def _joint_state(layout: RecordLayout, names: tuple[str, ...], *fields: int) -> None:
    """sensor_msgs/JointState: header (stamp, frame_id ""), name, then position, velocity,
    effort with ``fields`` values each (variables)."""
    layout.stamp()
    layout.string("")
    layout.strings(names)
    for n in fields:
        layout.sequence_length(n)
        layout.var("d", n)


def _imu(layout: RecordLayout) -> None:
    """sensor_msgs/Imu as ebus_plant.ros_messages builds it: angular_velocity.z, linear_acceleration
    x and y variable; no orientation estimate (covariance[0] -1, REP 145)."""
    layout.stamp()
    layout.string(BODY_FRAME)
    layout.const("d", 0.0, 0.0, 0.0, 1.0)  # orientation: the identity quaternion
    layout.const("d", -1.0, *[0.0] * 8)
    layout.const("d", 0.0, 0.0)
    layout.var("d")  # angular_velocity.z
    layout.const("d", *[0.0] * 9)
    layout.var("d", 2)  # linear_acceleration x, y
    layout.const("d", 0.0, *[0.0] * 9)


def _odometry(layout: RecordLayout) -> None:
    """nav_msgs/Odometry as ebus_plant.ros_messages builds it: position x, y, orientation z, w, linear
    x, y and angular z variable; covariances zero."""
    layout.stamp()
    layout.string(ROAD_FRAME)
    layout.string(BODY_FRAME)
    layout.var("d", 2)  # position x, y
    layout.const("d", 0.0, 0.0, 0.0)  # position z, orientation x, y
    layout.var("d", 2)  # orientation z, w
    layout.const("d", *[0.0] * 36)
    layout.var("d", 2)  # linear x, y
    layout.const("d", 0.0, 0.0, 0.0)  # linear z, angular x, y
    layout.var("d")  # angular z
    layout.const("d", *[0.0] * 36)


_powertrain = operator.attrgetter(*POWERTRAIN_FIELDS)

#: The cycle's messages of fixed shape, in the order written: topic, its layout, and its
#: variables after the header stamp from (sensors, truth, ECU outputs by node name). Each
#: mirrors the builder named in the comment (ebus_plant.ros_messages, the ECU nodes' io_messages).
FIXED: tuple[tuple[Any, Callable[[RecordLayout], None], Callable[..., Any]], ...] = (
    (CLOCK, lambda lay: lay.stamp(), lambda s, tr, o: ()),  # wire.io_messages
    (
        IO_WHEEL_SPEED,
        lambda lay: _joint_state(lay, WHEELS, 0, 4, 0),
        lambda s, tr, o: s.wheel_speed_rad_s,
    ),
    (
        IO_BRAKE_PRESSURE,
        lambda lay: _joint_state(lay, PRESSURE_CHANNELS, 0, 0, 5),
        lambda s, tr, o: (*s.chamber_pressure_pa, s.foot_valve_pressure_pa),
    ),
    (IO_IMU, _imu, lambda s, tr, o: (s.yaw_rate_rad_s, s.accel_x_mps2, s.accel_y_mps2)),
    (
        IO_PEDAL,
        lambda lay: _joint_state(lay, DRIVER_CHANNELS, 2, 0, 0),
        lambda s, tr, o: (s.pedal, s.steer_rad),
    ),
    (
        IO_MOTOR,
        lambda lay: _joint_state(lay, MOTOR_CHANNEL, 1, 1, 1),
        lambda s, tr, o: (s.motor_angle_rad, s.motor_speed_rad_s, s.motor_torque_nm),
    ),
    (  # wire.truth_messages
        PLANT_ODOM,
        _odometry,
        lambda s, tr, o: (
            tr.x_m,
            tr.y_m,
            math.sin(0.5 * tr.yaw_rad),
            math.cos(0.5 * tr.yaw_rad),
            tr.vx_mps,
            tr.vy_mps,
            tr.yaw_rate_rad_s,
        ),
    ),
    (
        PLANT_WHEELS,
        lambda lay: _joint_state(lay, WHEELS, 0, 4, 4),
        lambda s, tr, o: (*tr.wheel_speed_rad_s, *tr.brake_torque_nm),
    ),
    (
        PLANT_TYRES,
        lambda lay: _joint_state(lay, WHEELS, 4, 4, 4),
        lambda s, tr, o: (*tr.slip, *tr.tyre_force_x_n, *tr.normal_load_n),
    ),
    (
        PLANT_BRAKES,
        lambda lay: _joint_state(lay, WHEELS, 4, 4, 4),
        lambda s, tr, o: (
            *tr.chamber_pressure_pa,
            *tr.pneumatic_torque_nm,
            *tr.motor_brake_torque_nm,
        ),
    ),
    (
        PLANT_POWERTRAIN,
        lambda lay: _joint_state(lay, POWERTRAIN_FIELDS, len(POWERTRAIN_FIELDS), 0, 0),
        lambda s, tr, o: _powertrain(tr),
    ),
    (  # BcuNode.io_messages
        IO_VALVE_CMD,
        lambda lay: _joint_state(lay, WHEELS, 4, 0, 0),
        lambda s, tr, o: o["bcu"].valve_cmd,
    ),
    (  # McuNode.io_messages
        IO_MOTOR_TORQUE_CMD,
        lambda lay: _joint_state(lay, MOTOR_CHANNEL, 0, 0, 1),
        lambda s, tr, o: (o["mcu"].torque_cmd_nm,),
    ),
)
#: The CAN senders in the order their messages are written: the BMS (the plant), the ECUs.
CAN_SENDERS = ("BMS", "BCU", "MCU", "VCU")


def diagnostics_cdr(t_ns: int, node_name: str, runtime: Any, values: dict[str, float]) -> bytes:
    """The CDR of `ebus_msgs_py.ecu_node.diagnostics_message` (diagnostic_msgs/
    DiagnosticArray: header, status[1]: level, name, message, hardware_id, values[])."""
    level, message = runtime.announcement(t_ns)
    w = CdrWriter()
    w.put("i", t_ns // _NS_PER_S)
    w.put("I", t_ns % _NS_PER_S)
    w.string("")
    w.sequence_length(1)
    w.put("B", level)
    w.string(node_name)
    w.string(message)
    w.string(runtime.dbc_node)
    w.sequence_length(len(values))
    for k, v in values.items():
        w.string(k)
        w.string(f"{v:g}")
    return w.data


class BatchRecording(_Recording):
    """`ReferenceBatchRecording`'s file, packed from the values (module docstring)."""

    def __init__(
        self,
        path: str | os.PathLike,
        metadata: Mapping[str, Any] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_chunk_age_s: float | None = DEFAULT_MAX_CHUNK_AGE_S,
    ) -> None:
        super().__init__(path, metadata, chunk_size, max_chunk_age_s)
        w = self.writer
        layout = RecordLayout()
        for topic, build, _ in FIXED:
            layout.record(w.channel_id(topic.name))
            build(layout)
        self._pack_fixed = layout.packer()
        self._fixed_layout = tuple(layout.offsets)
        self._fixed_topics = tuple(topic.name for topic, _, _ in FIXED)
        self._values = tuple(values for _, _, values in FIXED)
        self._fixed_size = layout.size
        self._can = tuple(
            (s, w.channel_id(can_topic_of(s).name), can_topic_of(s).name) for s in CAN_SENDERS
        )
        self._diagnostics_channel = w.channel_id(DIAGNOSTICS.name)
        self._cycles = 0

    def cycle(
        self,
        n: int,
        t_ns: int,
        sensors: Any,
        truth: Any,
        bus: Mapping[str, bytes],
        outputs: Mapping[str, Any],
        ecus: Mapping[str, Any],
    ) -> None:
        """As `ReferenceBatchRecording.cycle`."""
        self._cycles += 1
        seq = self._cycles & 0xFFFFFFFF  # every topic here has one message a cycle
        head = (seq, t_ns, t_ns, t_ns // _NS_PER_S, t_ns % _NS_PER_S)
        args: list[Any] = []
        for values in self._values:
            args += head
            args += values(sensors, truth, outputs)
        parts = [self._pack_fixed(*args)]
        offsets, topics, at = list(self._fixed_layout), list(self._fixed_topics), self._fixed_size
        for sender, channel, topic in self._can:
            data = bus[sender]
            parts += (
                _CAN_HEAD.pack(
                    Opcode.MESSAGE,
                    _CAN_FIXED + len(data),
                    channel,
                    seq,
                    t_ns,
                    t_ns,
                    ENCAPSULATION,
                    0,
                    0,
                    len(data),
                ),
                data,
            )
            offsets.append((channel, at))
            topics.append(topic)
            at += _CAN_HEAD.size + len(data)
        diagnostics = self.writer.counts[DIAGNOSTICS.name]
        for name, runtime in ecus.items():
            if runtime.diagnostics_due(n, t_ns):
                values = node_diagnostic_values(runtime, self._node_counters, 0.0)
                diagnostics += 1
                record = message_record(
                    self._diagnostics_channel,
                    diagnostics & 0xFFFFFFFF,
                    t_ns,
                    t_ns,
                    diagnostics_cdr(t_ns, name, runtime, values),
                )
                parts.append(record)
                offsets.append((self._diagnostics_channel, at))
                topics.append(DIAGNOSTICS.name)
                at += len(record)
        self.writer.write_block(b"".join(parts), t_ns, tuple(offsets), tuple(topics))
