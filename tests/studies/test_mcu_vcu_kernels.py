"""The MCU's and the VCU's steps as kernels (ebus_mcu/mcu.py `mcu_cycle`, ebus_vcu/vcu.py
`vcu_cycle`): compiled and interpreted give the same rows bit for bit over the rows of recorded
runs (an MCU fault, corrupt CAN frames, a regen stop, split mu), the record steps give what the
apps' rows hold, and each compiled kernel's cache key covers every source its code and
constants come from (the DBC too)."""

from __future__ import annotations

import math
import random
import struct

import numpy as np
import pytest

from ebus_mcu import mcu
from ebus_mcu.app import McuApp, McuIoInputs
from ebus_mcu.params import default_params_path, load_mcu_params
from ebus_msgs_py import can, e2e, frame_rows, kernels, rows
from ebus_msgs_py.canbus import CanReceiver
from ebus_msgs_py.e2e import E2EStatus
from ebus_sim.config.scenario import load
from ebus_sim.engines.batch import run_batch
from ebus_vcu import vcu
from ebus_vcu.app import VcuApp

RUNS = (
    ("mcu_fault_wet_50_laden", "proposed"),
    ("can_corrupt_wet_50_laden", "proposed_plus"),
    ("normal_regen_stop_50_laden", "regen_only"),
    ("split_mu_50_laden", "friction_only"),
)

pytestmark = pytest.mark.skipif(not kernels.available(), reason="numba not importable")


class _Log:
    """Per ECU, every cycle of a run: the rows its app's kernel function saw (x, u, y, out,
    copied) and the records around it (state before, inputs, params, state and outputs
    after), one of each per cycle."""

    def __init__(self) -> None:
        self.rows: dict[str, list[tuple]] = {"mcu": [], "vcu": []}
        self.records: dict[str, list[tuple]] = {"mcu": [], "vcu": []}


def _recording(m: pytest.MonkeyPatch, log: _Log) -> None:
    for name, module in (("mcu", mcu), ("vcu", vcu)):
        real = module.KERNEL.fn  # what the app runs interpreted (ebus_msgs_py.rows.StepRows)

        def kernel(x, u, pk, y, out, real=real, name=name):
            r = real(x, u, pk, y, out)
            log.rows[name].append((list(x), list(u), list(y), list(out)))
            return r

        m.setattr(module.KERNEL, "fn", kernel)
    real_mcu, real_vcu = McuApp.cycle, VcuApp.cycle

    def mcu_app_cycle(self, n, t_ns, io, rx):
        before = self.state
        inputs = mcu.McuInputs.from_rx(
            rx[mcu.REQUEST_FRAME], rx[mcu.BMS_FRAME], io.motor_speed_rad_s, io.motor_torque_nm
        )
        answer = real_mcu(self, n, t_ns, io, rx)
        log.records["mcu"].append((before, inputs, self.params, self.state, self.last))
        return answer

    def vcu_app_cycle(self, n, t_ns, io, rx):
        before, inputs = self.state, vcu.VcuInputs.from_rx(io.pedal, rx)
        answer = real_vcu(self, n, t_ns, io, rx)
        log.records["vcu"].append((before, inputs, self.params, self.state, self.last))
        return answer

    m.setattr(McuApp, "cycle", mcu_app_cycle)
    m.setattr(VcuApp, "cycle", vcu_app_cycle)


@pytest.fixture(scope="module")
def recorded() -> dict[str, _Log]:
    """Every run of `RUNS`, the apps interpreted (their kernel functions logged)."""
    logs = {}
    with pytest.MonkeyPatch.context() as m:
        m.setenv(kernels.ENV_SWITCH, "0")
        for scenario, strategy in RUNS:
            log = _Log()
            with pytest.MonkeyPatch.context() as mm:
                _recording(mm, log)
                sc, _ = load(scenario)
                run_batch(sc, strategy)
            for ecu in ("mcu", "vcu"):
                assert len(log.rows[ecu]) == len(log.records[ecu]) > 100, (scenario, ecu)
            logs[scenario] = log
    return logs


def _bits(row) -> bytes:
    return np.asarray(row, dtype=float).tobytes()


def _kernel_fn(module):
    return module.mcu_cycle if module is mcu else module.vcu_cycle


@pytest.mark.parametrize("ecu", [mcu, vcu], ids=["mcu", "vcu"])
@pytest.mark.parametrize("scenario", [r[0] for r in RUNS])
def test_compiled_and_interpreted_rows_are_the_same_bit_for_bit(recorded, scenario, ecu) -> None:
    log = recorded[scenario]
    name = ecu.__name__.split(".")[-1]
    for (x, u, y, out), (_, _, p, _, _) in zip(log.rows[name], log.records[name], strict=True):
        yi, oi = [0.0] * ecu.STATE_SIZE, [0.0] * ecu.OUTPUT_SIZE
        _kernel_fn(ecu)(x, u, rows.params_view(p, False), yi, oi)
        yc, oc = np.empty(ecu.STATE_SIZE), np.empty(ecu.OUTPUT_SIZE)
        ecu.KERNEL.call(np.array(x), np.array(u), rows.params_view(p, True), yc, oc)
        assert _bits(yi) == _bits(y) == yc.tobytes(), (scenario, x, u)
        assert _bits(oi) == _bits(out) == oc.tobytes(), (scenario, x, u)


def test_the_runs_reach_branches(recorded) -> None:
    """The recorded rows are not all alike: no request and no BMS frame yet (the first cycle),
    regen limited and not, the VCU in each mode, with MCU_Status timed out and corrupt."""
    flags, modes, regen, mcu_seen = 0, set(), set(), set()
    for log in recorded.values():
        for _, _, _, out in log.rows["mcu"]:
            flags |= int(out[mcu.O_FAULT_FLAGS])
            regen.add(out[mcu.O_REGEN_LIMIT] > 0.0)
        for _, u, _, out in log.rows["vcu"]:
            modes.add(int(out[vcu.O_MODE]))
            mcu_seen.add(u[vcu.U_MCU_STATUS])
    assert flags == mcu.FAULT_REQUEST_TIMEOUT | mcu.FAULT_BMS
    assert regen == {True, False}
    assert modes == {vcu.MODE_DRIVE, vcu.MODE_BRAKE, vcu.MODE_STANDSTILL}
    codes = frame_rows.E2E_CODE
    assert {codes[E2EStatus.TIMEOUT], codes[E2EStatus.BAD_CRC], codes[E2EStatus.OK]} <= mcu_seen


def _odd(rng: random.Random, v: float, lo: float, hi: float) -> float:
    """``v``, or now and then a value the DBC or the step refuses (out of range, not an
    integer, NaN, infinite)."""
    r = rng.random()
    if r < 0.8:
        return v
    return rng.choice([lo - 1.0, hi + 0.5, v + 0.5, math.nan, math.inf, -math.inf, lo, hi])


def _drawn_mcu(rng: random.Random, x: list, u: list) -> tuple[list, list]:
    """A recorded MCU row pair with drawn verdicts, values and state: every branch of the
    step (the request's faults and rejections, BMS faults and limits, any speed)."""
    x, u = list(x), list(u)
    n_codes = len(frame_rows.E2E_CODE)
    x[mcu.MS_TORQUE] = rng.uniform(-4000.0, 4000.0)
    x[mcu.MS_COUNTER] = rng.choice([math.nan, float(rng.randrange(16))])
    u[mcu.U_REQUEST_STATUS] = float(rng.choice([0, 0, 0, rng.randrange(n_codes)]))
    u[mcu.U_REQUEST_NONE] = float(rng.random() < 0.1)
    u[mcu.U_ALIVE_COUNTER] = rng.choice([x[mcu.MS_COUNTER], math.nan, float(rng.randrange(16))])
    for k, at in enumerate(mcu.RANGE_AT):
        lo, hi = mcu.RANGE_MIN[k], mcu.RANGE_MAX[k]
        v = rng.uniform(lo, hi) if not mcu.RANGE_ENUM[k] else float(rng.randint(int(lo), int(hi)))
        u[at] = _odd(rng, v, lo, hi)
    u[mcu.U_BMS_STATUS] = float(rng.choice([0, 0, 0, rng.randrange(n_codes)]))
    u[mcu.U_BMS_NONE] = float(rng.random() < 0.1)
    u[mcu.U_BMS_FAULT] = _odd(rng, 0.0, 0.0, 1.0)
    u[mcu.U_MAX_CHARGE_POWER] = _odd(rng, rng.uniform(0.0, 500.0), -10.0, 500.0)
    u[mcu.U_MAX_DISCHARGE_POWER] = _odd(rng, rng.uniform(0.0, 500.0), -10.0, 500.0)
    u[mcu.U_MOTOR_SPEED] = rng.uniform(-100.0, 600.0)
    u[mcu.U_MOTOR_TORQUE] = rng.uniform(-5000.0, 5000.0)
    return x, u


def _drawn_vcu(rng: random.Random, x: list, u: list) -> tuple[list, list]:
    """A recorded VCU row pair with drawn pedal, verdicts and values."""
    x, u = list(x), list(u)
    n_codes = len(frame_rows.E2E_CODE)
    x[vcu.VS_PEDAL] = rng.random()
    u[vcu.U_PEDAL] = _odd(rng, rng.random(), -0.2, 1.0)
    for none, status in (
        (vcu.U_BMS_NONE, vcu.U_BMS_STATUS),
        (vcu.U_BCU_NONE, vcu.U_BCU_STATUS),
        (vcu.U_MCU_NONE, vcu.U_MCU_STATUS),
    ):
        u[status] = float(rng.choice([0, 0, rng.randrange(n_codes)]))
        u[none] = float(rng.random() < 0.1)
    u[vcu.U_BMS_FAULT] = _odd(rng, 0.0, 0.0, 1.0)
    u[vcu.U_SOC] = _odd(rng, rng.uniform(0.0, 100.0), 0.0, 100.0)
    u[vcu.U_MAX_CHARGE_POWER] = _odd(rng, rng.uniform(0.0, 500.0), -10.0, 500.0)
    u[vcu.U_VEHICLE_REF_SPEED] = _odd(rng, rng.uniform(0.0, 10.0), 0.0, 150.0)
    u[vcu.U_MOTOR_SPEED] = _odd(rng, rng.uniform(-200.0, 200.0), -4000.0, 4000.0)
    return x, u


@pytest.mark.parametrize("ecu", [mcu, vcu], ids=["mcu", "vcu"])
def test_compiled_and_interpreted_agree_on_drawn_rows(recorded, ecu) -> None:
    """Recorded rows with drawn verdicts and values (the runs reach few of the faults): the
    same rows bit for bit, and every fault flag, rejection and mode among them."""
    name = ecu.__name__.split(".")[-1]
    log = recorded[RUNS[1][0]]
    rng = random.Random(25)
    draw = _drawn_mcu if ecu is mcu else _drawn_vcu
    flags, rejected, modes = 0, 0, set()
    for k in range(4000):
        x0, u0, _, _ = log.rows[name][k % len(log.rows[name])]
        p = log.records[name][0][2]
        x, u = draw(rng, x0, u0)
        yi, oi = [0.0] * ecu.STATE_SIZE, [0.0] * ecu.OUTPUT_SIZE
        _kernel_fn(ecu)(x, u, rows.params_view(p, False), yi, oi)
        yc, oc = np.empty(ecu.STATE_SIZE), np.empty(ecu.OUTPUT_SIZE)
        ecu.KERNEL.call(np.array(x), np.array(u), rows.params_view(p, True), yc, oc)
        assert _bits(yi) == yc.tobytes(), (x, u)
        assert _bits(oi) == oc.tobytes(), (x, u)
        if ecu is mcu:
            flags |= int(oi[mcu.O_FAULT_FLAGS])
            rejected += yi[mcu.MS_REJECTED] > x[mcu.MS_REJECTED]
        else:
            modes.add(int(oi[vcu.O_MODE]))
            rejected += yi[vcu.VS_REJECTED] > x[vcu.VS_REJECTED]
    assert rejected > 100
    if ecu is mcu:
        assert flags == 0b1111
    else:
        assert modes == {vcu.MODE_DRIVE, vcu.MODE_BRAKE, vcu.MODE_STANDSTILL}


@pytest.mark.parametrize("ecu", [mcu, vcu], ids=["mcu", "vcu"])
def test_the_record_step_gives_the_rows(recorded, ecu) -> None:
    name = ecu.__name__.split(".")[-1]
    for scenario, log in recorded.items():
        for before, inputs, p, after, last in log.records[name][::5]:
            state, outputs = ecu.step(before, inputs, p)
            assert repr(state) == repr(after), scenario
            assert repr(outputs) == repr(last), scenario
            assert rows.from_row(type(state), rows.to_row(state)) == state


def test_an_int_or_none_field_round_trips() -> None:
    for counter in (None, 0, 15):
        s = mcu.McuState(-12.5, counter, 3, 4, 5)
        row = rows.to_row(s)
        assert (row[mcu.MS_COUNTER] != row[mcu.MS_COUNTER]) == (counter is None)
        back = rows.from_row(mcu.McuState, row)
        assert back == s and type(back.last_request_counter) is type(counter)


def test_pedal_travel_rounds_as_python_does() -> None:
    """`vcu.round_tenth` is ``round(v, 1)`` bit for bit, interpreted and compiled: ties of the
    exact value to even, products that round onto a tie (0.15), signed zeros."""
    kernels.available()
    memo: dict = {}
    tenth = kernels.compiled_copy(vcu.round_tenth, {vcu.__name__}, memo)
    rng = random.Random(7)
    values = [rng.uniform(0.0, 100.0) for _ in range(20000)]
    values += [rng.uniform(-1e6, 1e6) for _ in range(2000)]
    values += [k / 100 for k in range(10001)] + [k / 20 - 100 for k in range(4001)]
    values += [0.0, -0.0, 0.15, 0.25, 2.675, -0.04, -0.05, 1e-300, -1e-300, 99.95, 100.0]
    for v in values:
        want = struct.pack("d", round(v, 1))
        assert struct.pack("d", vcu.round_tenth(v)) == want, v
        assert struct.pack("d", tenth(v)) == want, v


@pytest.mark.parametrize("compiled", ["0", "1"])
def test_non_finite_motor_feedback_raises(monkeypatch, compiled) -> None:
    monkeypatch.setenv(kernels.ENV_SWITCH, compiled)
    app = McuApp(load_mcu_params(default_params_path()))
    rx = CanReceiver("MCU")
    with pytest.raises(ValueError, match="non-finite motor feedback"):
        app.cycle(0, 0, McuIoInputs(math.nan, 0.0), rx)
    assert app.state == mcu.initial_state() and app.last is None
    u = np.zeros(mcu.INPUT_SIZE)
    u[mcu.U_MOTOR_SPEED] = math.inf
    x = np.array(rows.to_row(mcu.initial_state()))
    y, out = np.empty(mcu.STATE_SIZE), np.empty(mcu.OUTPUT_SIZE)
    with pytest.raises(ValueError, match="non-finite motor feedback"):  # the kernel's own check
        mcu.KERNEL.call(x, u, rows.params_view(app.params, True), y, out)


@pytest.mark.parametrize("ecu", [mcu, vcu], ids=["mcu", "vcu"])
def test_the_cache_key_covers_every_compiled_source(ecu) -> None:
    entry = ecu.KERNEL.dispatcher()
    assert entry.py_func.__closure__[0].cell_contents == ecu.KERNEL.source_hash
    hashed = {m.__name__ for m in ecu.KERNEL.hashed_modules}
    sources = {f.__module__ for f in ecu.KERNEL.memo}
    assert sources == {ecu.__name__, "ebus_msgs_py.frame_rows"}
    assert sources <= hashed, sources - hashed
    # the constants: the DBC's ranges, the rows' layouts, the receiver verdicts' codes
    files = {m.__file__ for m in ecu.KERNEL.hashed_modules}
    assert {can.dbc_path(), rows.__file__, e2e.__file__} <= files
