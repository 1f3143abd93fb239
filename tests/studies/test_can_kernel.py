"""The CAN layer as a kernel (ebus_msgs_py/can_kernel.py `can_step`): compiled and interpreted
give the same bytes, values and stream state bit for bit, over the bus traffic of recorded runs
(corrupt frames, a dead MCU, regen stops, split mu) and over drawn traffic (every frame, values
across each signal's range and beyond it, corrupt payloads, lost, repeated and jumping alive
counters, wrong lengths, foreign IDs, partial messages), and the kernel's cache key covers its
sources and the DBC."""

from __future__ import annotations

import copy
import math
import random

import numpy as np
import pytest

from ebus_msgs_py import can, can_codec, can_kernel, canbus, e2e, kernels, rows
from ebus_msgs_py.can import CanEncodeError, matrix, pack_can_frame
from ebus_msgs_py.canbus import CanReceiver, CanTransmitter, FrameFault
from ebus_msgs_py.e2e import E2EParams
from ebus_msgs_py.topics import CYCLE_NS
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not importable")

RUNS = (
    ("can_corrupt_wet_50_laden", "proposed_plus"),
    ("mcu_fault_wet_50_laden", "proposed"),
    ("normal_regen_stop_50_laden", "regen_only"),
    ("split_mu_50_laden", "friction_only"),
)
NODES = ("BCU", "MCU", "VCU")
SENDERS = ("BCU", "MCU", "VCU", "BMS")
CAN = matrix()


def interpreted(m: pytest.MonkeyPatch) -> None:
    """From here on the CAN layer runs interpreted (the receivers, transmitters and matrix
    calls made after)."""
    m.setattr(can_kernel, "compiled", lambda: False)


def bits(row) -> bytes:
    return np.asarray(row, dtype=np.float64).tobytes()


def same_receivers(a: CanReceiver, b: CanReceiver, where: str) -> None:
    """Rows, values, verdicts and counts of two receivers equal bit for bit."""
    assert bits(a._s) == bits(b._s), where
    assert bits(a._vals) == bits(b._vals), where
    assert a.unknown == b.unknown, where
    for name, ra in a.frames.items():
        rb = b[name]
        va, vb = ra.values, rb.values
        assert (va is None) == (vb is None), (where, name)
        if va is not None:
            assert list(va) == list(vb) and bits(list(va.values())) == bits(list(vb.values()))
        assert (ra.status, ra.state, ra.valid, ra.last_verdict) == (
            rb.status,
            rb.state,
            rb.valid,
            rb.last_verdict,
        ), (where, name)
        sa, sb = ra.stream, rb.stream
        for k in ("ok", "errors", "lost", "invalid_entries", "recoveries", "reason", "bad_run"):
            assert getattr(sa, k) == getattr(sb, k), (where, name, k)


@pytest.fixture(scope="module")
def recorded() -> dict[tuple[str, str], tuple[list, list]]:
    """Per run of `RUNS`: (its bus log, every CanTransmitter.cycle call: sender, n, values)."""
    out = {}
    real = CanTransmitter.cycle
    for scenario, strategy in RUNS:
        calls: list[tuple[str, int, dict]] = []

        def cycle(self, n, values, calls=calls):
            calls.append((self.sender, n, copy.deepcopy(dict(values))))
            return real(self, n, values)

        CanTransmitter.cycle = cycle
        try:
            result = run_batch(load(scenario)[0], strategy, keep_bus_log=True)
        finally:
            CanTransmitter.cycle = real
        out[(scenario, strategy)] = (result.bus_log, calls)
    return out


@pytest.mark.parametrize("run", RUNS, ids=[r[0] for r in RUNS])
def test_receivers_agree_over_recorded_traffic(recorded, run, monkeypatch) -> None:
    bus_log, _ = recorded[run]
    fast = {n: CanReceiver(n) for n in NODES}
    with monkeypatch.context() as m:
        interpreted(m)
        slow = {n: CanReceiver(n) for n in NODES}
    assert all(r.compiled for r in fast.values()) and not any(r.compiled for r in slow.values())
    last_t = None
    for t_ns, _sender, buf in bus_log:
        if t_ns != last_t:
            for node in NODES:
                fast[node].poll(t_ns)
                slow[node].poll(t_ns)
                same_receivers(fast[node], slow[node], f"{run} poll {t_ns}")
            last_t = t_ns
        for node in NODES:
            fast[node].receive(buf, t_ns)
            slow[node].receive(buf, t_ns)
            same_receivers(fast[node], slow[node], f"{run} {t_ns}")


@pytest.mark.parametrize("run", RUNS, ids=[r[0] for r in RUNS])
def test_transmitters_agree_over_recorded_values(recorded, run, monkeypatch) -> None:
    bus_log, calls = recorded[run]
    faults = [FrameFault("frame_corrupt", probability=0.2, seed=3)]
    fast = {s: (CanTransmitter(s), CanTransmitter(s, faults)) for s in SENDERS}
    with monkeypatch.context() as m:
        interpreted(m)
        slow = {s: (CanTransmitter(s), CanTransmitter(s, faults)) for s in SENDERS}
    sent = {s: [] for s in SENDERS}
    for sender, n, values in calls:
        for a, b in zip(fast[sender], slow[sender], strict=True):
            got = a.cycle(n, values)
            assert got == b.cycle(n, values), (run, sender, n)
            assert a.counters == b.counters and bits(a._counters) == bits(b._counters)
            assert (a.sent, a.corrupted) == (b.sent, b.corrupted)
            if not a.faults:
                sent[sender].append(got)
    # the run itself sent these bytes (a sender without wire faults: the log's, cycle by cycle)
    scenario = load(run[0])[0]
    for s in SENDERS:
        logged = [buf for _, sender, buf in bus_log if sender == s]
        if not scenario.frame_faults_of(s) and s != "MCU":  # the MCU of mcu_fault dies
            assert sent[s] == logged, (run, s)


def drawn_values(rng: random.Random, name: str, i: int) -> dict[str, float]:
    """Values of frame ``name``'s application signals: across the range, on the quantisation
    grid (ties of the rounding), the bounds, and now and then one the DBC refuses."""
    sigs = {k: s for k, s in CAN.frame(name).signals.items() if k not in can.E2E_SIGNALS}
    vals = {k: rng.uniform(s.minimum, s.maximum) for k, s in sigs.items()}
    for k, s in sigs.items():
        r = rng.random()
        if r < 0.2:
            steps = round((vals[k] - s.offset) / s.scale) + (0.5 if r < 0.1 else 0.0)
            vals[k] = min(max(s.offset + steps * s.scale, s.minimum), s.maximum)
        elif r < 0.3:
            vals[k] = s.minimum if r < 0.25 else s.maximum
        elif r < 0.32:
            vals[k] = rng.choice([math.nan, math.inf, -math.inf, s.maximum + s.scale])
        elif r < 0.34:
            vals[k] = s.minimum - (s.maximum - s.minimum) * 1e-9 - 1e-12
        elif r < 0.36:
            vals[k] = int(s.minimum) if i % 2 else True
    if i % 97 == 0:
        vals.pop(next(iter(vals)))
    if i % 89 == 0:
        vals["NoSuchSignal"] = 1.0
    return vals


def encode_or_error(name: str, vals: dict, counter: int) -> bytes | str:
    try:
        return CAN.encode(name, vals, counter)
    except CanEncodeError as exc:
        return f"CanEncodeError: {exc}"


@pytest.mark.parametrize("name", sorted(CAN.frames))
def test_encode_and_decode_agree_over_drawn_values(name, monkeypatch) -> None:
    rng = random.Random(name)
    cases = [(drawn_values(rng, name, i), rng.randrange(-20, 40)) for i in range(1500)]
    fast = [encode_or_error(name, v, c) for v, c in cases]
    spec = CAN.frame(name)
    payloads = [bytes(rng.getrandbits(8) for _ in range(spec.length)) for _ in range(1500)]
    payloads += [bytes(spec.length), b"\xff" * spec.length]
    fast_rx = [CAN.decode(spec.frame_id, d)[1] for d in payloads]
    with monkeypatch.context() as m:
        interpreted(m)
        assert [encode_or_error(name, v, c) for v, c in cases] == fast
        slow_rx = [CAN.decode(spec.frame_id, d)[1] for d in payloads]
    assert sum(isinstance(f, str) for f in fast) > 50  # the refusals were exercised
    for a, b in zip(fast_rx, slow_rx, strict=True):
        assert list(a) == list(b) and bits(list(a.values())) == bits(list(b.values()))


def drawn_cycle(rng: random.Random, sender: str, counters: dict[str, int]) -> bytes:
    """One drawn bus cycle of ``sender``'s frames: good, lost, corrupt, repeated or jumping
    counters, a wrong length, a foreign ID; now and then not a message of frames at all."""
    out = []
    for spec in CAN.sent_by(sender):
        fate = rng.random()
        c = counters.get(spec.name, 0)
        if fate < 0.1:  # lost
            counters[spec.name] = c + 1
            continue
        if fate < 0.15:  # repeated
            c -= 1
        elif fate < 0.2:  # the counter jumps
            c += rng.randrange(2, 16)
        counters[spec.name] = c + 1
        vals = drawn_values(rng, spec.name, 1)
        data = encode_or_error(spec.name, vals, c)
        if isinstance(data, str):
            continue
        if 0.2 <= fate < 0.27:
            b = bytearray(data)
            bit = rng.randrange(0, 8 * len(b))
            b[bit // 8] ^= 1 << (bit % 8)
            data = bytes(b)
        elif 0.27 <= fate < 0.29:
            data = data[: rng.randrange(0, len(data))]
        out.append(pack_can_frame(spec.frame_id, data))
        if 0.29 <= fate < 0.3:
            out.append(pack_can_frame(0x7AB, data))
    buf = b"".join(out)
    r = rng.random()
    if r < 0.01:
        return buf[:-3]  # a partial frame
    if r < 0.02 and buf:
        return buf[:4] + b"\x09" + buf[5:]  # a length above 8
    return buf


@pytest.mark.parametrize(
    "params",
    [E2EParams(), E2EParams(max_counter_gap=1, window_checks=4, max_bad_run=1, recovery_ok_run=2)],
    ids=["default", "tight"],
)
def test_receivers_agree_over_drawn_traffic(params, monkeypatch) -> None:
    rng = random.Random(str(params))
    fast = {n: CanReceiver(n, e2e=params) for n in NODES}
    with monkeypatch.context() as m:
        interpreted(m)
        slow = {n: CanReceiver(n, e2e=params) for n in NODES}
    counters: dict[str, int] = {}
    t_ns, states = 0, set()
    for k in range(3000):
        t_ns += CYCLE_NS * (1 if rng.random() < 0.97 else rng.randrange(2, 12))
        outage = k % 400 < 30  # of every sender
        bufs = [] if outage else [drawn_cycle(rng, s, counters) for s in SENDERS]
        for node in NODES:
            for buf in bufs:
                fast[node].receive(buf, t_ns)
                slow[node].receive(buf, t_ns)
            fast[node].poll(t_ns)
            slow[node].poll(t_ns)
            same_receivers(fast[node], slow[node], f"cycle {k}")
            states |= {rx.state for rx in fast[node].frames.values()}
    assert {e2e.E2EState.VALID, e2e.E2EState.INVALID} <= states  # the state machine moved
    assert all(rx.stream.invalid_entries > 0 for r in fast.values() for rx in r.frames.values())
    assert sum(r.unknown for r in fast.values()) > 0


def test_the_cache_key_covers_its_sources_and_the_dbc() -> None:
    kernel = can_kernel.KERNEL
    entry = kernel.dispatcher()
    assert entry.py_func.__closure__[0].cell_contents == kernel.source_hash
    hashed = {m.__name__ for m in kernel.hashed_modules}
    sources = {f.__module__ for f in kernel.memo}
    assert sources == {e2e.__name__, can_codec.__name__, can_kernel.__name__}
    assert sources <= hashed
    files = {m.__file__ for m in kernel.hashed_modules}
    assert {can.dbc_path(), rows.__file__} <= files
    assert canbus.CanReceiver("BCU").compiled  # the receivers here ran compiled
