"""The batch engine's MCAP: the recording a lockstep graph run writes, without a ROS graph.

`BatchRecording.cycle` is called once per lockstep cycle n (t_n = n * CYCLE_NS) after every
ECU computed it, and writes what the graph's nodes publish in that cycle, built with the nodes'
own functions and serialised with rclpy's serialize_message (no context, no DDS):

- the plant: /clock, the /io sensor lines, the ground truth (ebus_plant.wire) and the BMS's CAN
  cycle n;
- every ECU (bcu, mcu, vcu, as the graph runner names the nodes): its /io outputs (the node
  class's static ``io_messages``), its CAN cycle n, and (as the node: every DIAG_EVERY_CYCLES
  cycles and when its announcement changes, `EcuRuntime.diagnostics_due`) its
  /diagnostics (ebus_msgs_py.ecu_node.diagnostics_message).

Log times are the lockstep recorder's (recording.recorder): the header stamp t_n for stamped
types, k * CYCLE_NS for the k-th message of a CAN topic, which in lockstep is the sender's
cycle k, so t_n again. Channels, schemas, QoS metadata and the ``ebus`` record are written by
the same `McapWriter` calls as the recorder's, with its default chunking.

Not the same as a graph recording: the order of messages of different topics (or of different
nodes on /diagnostics) at one log time, which in the graph is the order DDS delivered them;
and the raw CDR bytes (rclpy leaves alignment padding uninitialised). The node counters a batch
run cannot have are fixed at their lockstep values: ``rejected_inputs`` 0 (the batch engine
hands the ECUs the plant's values, not messages to reject; a graph run counts a rejection only
for a non-finite value on an /io line), ``deadline_misses`` 0 and ``max_jitter_s`` 0 (no timer
in lockstep).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from rclpy.serialization import serialize_message

from ebus_bcu.bcu_node import BcuNode
from ebus_mcu.mcu_node import McuNode
from ebus_msgs_py.ecu_node import (
    NODE_COUNTERS,
    diagnostics_message,
    node_diagnostic_values,
)
from ebus_msgs_py.io import can_cycle_message
from ebus_msgs_py.topics import CAN_BMS, DIAGNOSTICS, TOPIC_TABLE, can_topic_of
from ebus_plant.wire import io_messages, truth_messages
from ebus_sim.recording.writer import McapWriter
from ebus_vcu.vcu_node import VcuNode

#: The ECU node classes by node name: their ``io_messages`` build the /io outputs.
NODE_CLASSES = {"bcu": BcuNode, "mcu": McuNode, "vcu": VcuNode}


class BatchRecording:
    """Writes a batch run as the graph's lockstep recorder would (module docstring).

    ``metadata``: the ``ebus`` record (scenario, strategy, parameters, version), as the runner
    hands it to the recorder. Use as a context manager or call `close`.
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None) -> None:
        self.writer = McapWriter(path)
        self.writer.add_ebus_metadata(**dict(metadata or {}))
        self.writer.add_table_topics(TOPIC_TABLE)
        self._node_counters = dict.fromkeys(NODE_COUNTERS, 0)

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

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> BatchRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
