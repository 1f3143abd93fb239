"""The lockstep protocol: when a node may compute bus cycle n. Pure Python, no rclpy.

Cycle n is at t_n = n * CYCLE_NS (10 ms). Per cycle:

1. The plant publishes, stamped t_n: /clock, its /io sensor topics, the ground truth, and the
   BMS's CAN cycle n on /can/bms_tx.
2. An ECU computes cycle n once it holds (a) every /io input it subscribes to stamped t_n and
   (b) from every CAN topic it subscribes to, that sender's cycles 0..n-1 (the bus delivers a
   frame one cycle after it is sent, like a real ECU that reads the bus at the start of its
   task). It then publishes its /io outputs stamped t_n and exactly one CAN cycle message (with
   the frames due in that cycle, possibly none).
3. The plant integrates from t_n to t_n+1 once it holds every /io command stamped t_n (the
   BCU's valve states, the MCU's torque command), applying them over that interval. The VCU,
   which drives no I/O line, cannot fall behind either: the BCU and MCU wait for its CAN cycle
   n-1 before they answer cycle n. (Three fewer messages per cycle than an explicit CAN
   acknowledgement to the plant, and the same inputs for every step.)

DDS delivers each publisher's messages reliably and in order, so the k-th message received on a
CAN topic is that sender's cycle k-1; no time stamp is needed inside CAN data. Inputs arrive in
any order; the gate buffers CAN cycles so that cycle n never sees a frame sent in cycle n.
Because every input of every step is fixed by this rule, a lockstep run is bit-reproducible,
in one process or in many. In realtime mode the gate is not used: nodes run on timers and use
the latest data.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass
class CycleGate:
    """Tracks one node's inputs for lockstep.

    ``io_inputs``: names of stamped inputs needed at the cycle itself (stamp == t_n).
    ``can_inputs``: names of CAN topics whose cycles 0..n-1 are needed (``can_lag`` = 1), or
    0..n (``can_lag`` = 0: the same cycle).
    """

    io_inputs: Iterable[str]
    can_inputs: Iterable[str]
    can_lag: int = 1
    cycle: int = 0  # the next cycle to compute
    _io: dict[str, dict[int, object]] = field(default_factory=dict)
    _can: dict[str, deque] = field(default_factory=dict)
    _can_count: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.io_inputs = tuple(self.io_inputs)
        self.can_inputs = tuple(self.can_inputs)
        self._io = {k: {} for k in self.io_inputs}
        self._can = {k: deque() for k in self.can_inputs}
        self._can_count = dict.fromkeys(self.can_inputs, 0)

    def put_io(self, name: str, cycle: int, msg: object) -> None:
        """A stamped input for ``cycle`` (older cycles than the next one are ignored)."""
        if cycle >= self.cycle:
            self._io[name][cycle] = msg

    def put_can(self, name: str, msg: object) -> None:
        """The next CAN cycle message of topic ``name`` (its index is its arrival order)."""
        self._can[name].append((self._can_count[name], msg))
        self._can_count[name] += 1

    def ready(self) -> bool:
        n = self.cycle
        need = n + 1 - self.can_lag  # CAN cycles 0..need-1 must have arrived
        if any(self._can_count[k] < need for k in self.can_inputs):
            return False
        return all(n in self._io[k] for k in self.io_inputs)

    def take(self) -> tuple[int, dict[str, object], list[tuple[str, object]]]:
        """Consume cycle n: its io inputs and the CAN messages now deliverable, in order.

        Returns (n, {io name: msg}, [(can topic, msg), ...]) and advances to n + 1.
        """
        if not self.ready():
            raise RuntimeError(f"cycle {self.cycle} is not ready")
        n = self.cycle
        io = {k: self._io[k].pop(n) for k in self.io_inputs}
        limit = n + 1 - self.can_lag
        can = []
        for k in self.can_inputs:
            q = self._can[k]
            while q and q[0][0] < limit:
                can.append((k, q.popleft()[1]))
        self.cycle = n + 1
        return n, io, can

    def waiting_for(self) -> list[str]:
        """What cycle n still lacks (for diagnostics of a stalled lockstep)."""
        n = self.cycle
        need = n + 1 - self.can_lag
        missing = [k for k in self.io_inputs if n not in self._io[k]]
        missing += [
            f"{k} ({self._can_count[k]}/{need})"
            for k in self.can_inputs
            if self._can_count[k] < need
        ]
        return missing
