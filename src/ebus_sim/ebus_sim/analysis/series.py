"""One run's time series (`RunSeries`), from the batch engine or from a recording.

`series_from_mcap` builds a `RunSeries` from a recording's ground truth (/plant/odom,
/plant/wheels, /plant/tyres, /plant/brakes, /plant/powertrain), the driver's /io/pedal, the
modulators' solenoid lines (/io/valve_cmd: what drives the coils, not an ECU's belief), the
run's parameters (metadata) and the BCU's CAN status (its ABS flags per wheel and warning lamp:
the ECU's view, kept apart from the truth), resampled onto the time base of /plant/odom. The
batch engine builds the same series from the same quantities (`engines.batch._Recorder`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ebus_msgs_py import topics as T
from ebus_msgs_py.topics import DRIVER_CHANNELS, WHEELS
from ebus_sim.recording.layout import McapFileError

#: /plant/powertrain channels `series_from_mcap` reads, by their names in recordings made
#: before 2026-12-16 (same units and signs: only the names changed).
OLD_POWERTRAIN_NAMES = {
    "battery_discharge_power_w": "battery_power_w",
    "battery_net_discharge_energy_j": "battery_terminal_energy_j",
}

#: The topics `series_from_mcap` reads.
_WANTED = (
    T.PLANT_ODOM,
    T.PLANT_WHEELS,
    T.PLANT_TYRES,
    T.PLANT_BRAKES,
    T.PLANT_POWERTRAIN,
    T.IO_PEDAL,
    T.IO_VALVE_CMD,
    T.CAN_BCU,
)


@dataclass(frozen=True, eq=False)
class RunSeries:
    """One run's time series on a common time base, SI units.

    Shapes: ``(N,)`` per sample, ``(N, 4)`` per wheel in WHEELS order (fl, fr, rl, rr).
    Signs: slip positive in braking; brake torques positive = braking; motor shaft torque
    positive = driving (negative = regen); battery power and net energy at the terminals
    positive = out of the battery (discharge), as in the plant's truth and on the wire;
    `net_energy_in_j` turns them into the energy recovered (the metric regen_energy_j).
    Optional series are None when not available; the metrics that need them are then None.
    """

    t_s: np.ndarray
    vx_mps: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rate_rad_s: np.ndarray
    wheel_speed_rad_s: np.ndarray
    slip: np.ndarray  # the plant's kinematic slip (its own wheel radius), braking positive
    brake_torque_nm: np.ndarray
    pedal: np.ndarray
    steer_rad: np.ndarray
    pneumatic_torque_nm: np.ndarray | None = None
    motor_brake_torque_nm: np.ndarray | None = None
    chamber_pressure_pa: np.ndarray | None = None
    motor_torque_nm: np.ndarray | None = None
    battery_discharge_power_w: np.ndarray | None = None
    battery_net_discharge_energy_j: np.ndarray | None = None  # cumulative, as recorded
    soc: np.ndarray | None = None  # 0..1
    mu_peak: np.ndarray | None = None  # (N, 4) road peak friction under each wheel
    slip_opt: np.ndarray | None = None  # (N, 4) slip of that peak (Surface.lambda_peak)
    applied_brake_torque_nm: np.ndarray | None = None  # (N, 4) plant.Truth, braking positive
    normal_load_n: np.ndarray | None = None  # (N, 4) tyre normal load F_z (>= 0), /plant/tyres
    lambda_star: float | np.ndarray | None = None  # the BCU's target slip: scalar, (N,), (N, 4)
    strategy: str = ""
    scenario: str = ""
    reservoir_pressure_pa: np.ndarray | None = None  # service reservoir, gauge
    air_used_nl: np.ndarray | None = None  # cumulative, normal litres (1.01325 bar, 0 C)
    reservoir_free_air_nl: np.ndarray | None = None  # free air in the reservoir, normal litres
    # (N, 4) the modulators' solenoid lines (/io/valve_cmd): +1 inflate, 0 hold, -1 exhaust,
    # the command in force at each sample (it acts from then on, after the valve latency)
    valve_cmd: np.ndarray | None = None
    # The BCU's view (decoded BCU_Status frames on the bus, latest at each sample): not truth.
    bcu_abs_active: np.ndarray | None = None  # (N, 4) bool, AbsActiveFL..RR
    bcu_abs_warning: np.ndarray | None = None  # (N,) bool, AbsWarningLamp (when the DBC has it)
    # Every node's parameters of the run ({node: {name: value}}, as in the recording's
    # metadata): the plant's calibration and road for the metrics that need them (k_M).
    parameters: Mapping[str, Any] | None = None
    # The run's plant calibration (ebus_plant.params.PlantParams): handed over by the batch
    # engine, read from ``parameters`` by `series_from_mcap`; None: the metrics try
    # ``parameters`` themselves (and say why they cannot).
    plant_params: Any = None

    def __post_init__(self) -> None:
        n = np.asarray(self.t_s).shape[0]
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            if isinstance(v, np.ndarray) and v.ndim >= 1 and name != "lambda_star":
                if v.shape[0] != n:
                    raise ValueError(f"RunSeries.{name}: {v.shape[0]} samples, t_s has {n}")
                if v.ndim == 2 and v.shape[1] != len(WHEELS):
                    raise ValueError(f"RunSeries.{name}: shape {v.shape}, expected (N, 4)")
        if n < 2:
            raise ValueError(f"RunSeries: {n} samples, need at least 2")
        if np.any(np.diff(self.t_s) <= 0):
            raise ValueError("RunSeries.t_s must be strictly increasing")

    def net_energy_in_j(self) -> np.ndarray | None:
        """Cumulative net energy INTO the battery at its terminals since the first sample [J]
        (positive = charged): minus the net discharge energy, or minus the integral of the
        discharge power where only that is recorded; None when neither is. The metric
        regen_energy_j is its final value; this is the one place where that sign turns."""
        if self.battery_net_discharge_energy_j is not None:
            e = np.asarray(self.battery_net_discharge_energy_j, dtype=float)
            return e[0] - e
        if self.battery_discharge_power_w is not None:
            p = np.asarray(self.battery_discharge_power_w, dtype=float)
            steps = 0.5 * (p[1:] + p[:-1]) * np.diff(self.t_s)
            return -np.concatenate([[0.0], np.cumsum(steps)])
        return None

    @property
    def path_m(self) -> np.ndarray:
        """Distance travelled along the path from the first sample."""
        step = np.hypot(np.diff(self.x_m), np.diff(self.y_m))
        return np.concatenate([[0.0], np.cumsum(step)])


# ---------------------------------------------------------------------------------------------
# from a recording


def _find_key(tree: Any, names: Sequence[str], prefer: str = "") -> Any:
    """First value under any of ``names`` in nested mappings (a branch named ``prefer`` first)."""
    if isinstance(tree, Mapping):
        for name in names:
            if name in tree and not isinstance(tree[name], Mapping):
                return tree[name]
        keys = sorted(tree, key=lambda k: (prefer not in str(k)))
        for k in keys:
            found = _find_key(tree[k], names, prefer)
            if found is not None:
                return found
    return None


#: BCU_Status as decoded from one CAN cycle: (AbsActiveFL..RR, AbsWarningLamp or None when
#: the frame has no such signal).
BcuStatus = tuple[tuple[bool, bool, bool, bool], bool | None]
BCU_WARNING_SIGNAL = "AbsWarningLamp"


def bcu_status_of_cycle(cycle: bytes) -> BcuStatus | None:
    """The last BCU_Status frame in one CAN cycle of the BCU (N * 16 bytes, SocketCAN frames),
    decoded through the DBC; None when the cycle has none (the frame is sent every 20 ms, the
    cycle is 10 ms). The graph's recording and the batch engine both read the flags here."""
    from ebus_msgs_py.can import matrix, unpack_can_frames

    can = matrix()
    status_id = can.frame("BCU_Status").frame_id
    found = None
    for fid, data in unpack_can_frames(cycle):
        if fid == status_id:
            _, values = can.decode(fid, data)
            flags = tuple(bool(values[f"AbsActive{w.upper()}"]) for w in WHEELS)
            lamp = values.get(BCU_WARNING_SIGNAL)
            found = (flags, None if lamp is None else bool(lamp))
    return found


def latest_status_at(
    t_s: np.ndarray, stamps_s: np.ndarray, statuses: Sequence[BcuStatus]
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(N, 4) ABS flags and (N,) warning lamp of the latest status stamped at or before each
    sample (False before the first); (None, None) without any status, lamp None without it."""
    if not statuses:
        return None, None
    k = np.searchsorted(np.asarray(stamps_s, dtype=float), t_s, side="right") - 1
    have = k >= 0
    kk = np.clip(k, 0, None)
    flags = np.asarray([st[0] for st in statuses], dtype=bool)
    abs_active = np.where(have[:, None], flags[kk], False)
    if any(st[1] is None for st in statuses):
        return abs_active, None
    lamp = np.asarray([st[1] for st in statuses], dtype=bool)
    return abs_active, np.where(have, lamp[kk], False)


@dataclass
class _Joint:
    t_ns: list[int] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    position: list[list[float]] = field(default_factory=list)
    velocity: list[list[float]] = field(default_factory=list)
    effort: list[list[float]] = field(default_factory=list)


@dataclass
class _Recorded:
    """The messages `series_from_mcap` uses, as read (file order)."""

    odom_t_ns: list[int] = field(default_factory=list)
    odom: list[tuple[float, float, float, float]] = field(default_factory=list)  # x, y, vx, yaw
    joints: dict[str, _Joint] = field(default_factory=dict)  # JointState topics by name
    bcu_status: list[tuple[int, BcuStatus]] = field(default_factory=list)  # (log time, status)


def _read_recording(path: str | os.PathLike, rep: Any) -> _Recorded:
    """Read the `_WANTED` topics of ``path``, filling ``rep`` (a `reader.ReadReport`)."""
    from ebus_sim.recording.reader import iter_messages

    rec = _Recorded(joints={t.name: _Joint() for t in _WANTED})
    for m in iter_messages(path, [t.name for t in _WANTED], report=rep):
        msg = m.decoded
        if m.topic == T.PLANT_ODOM.name:
            rec.odom_t_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            rec.odom.append(
                (
                    msg.pose.pose.position.x,
                    msg.pose.pose.position.y,
                    msg.twist.twist.linear.x,
                    msg.twist.twist.angular.z,
                )
            )
        elif m.topic == T.CAN_BCU.name:
            status = bcu_status_of_cycle(bytes(msg.data))
            if status is not None:
                rec.bcu_status.append((m.log_time_ns, status))
        else:
            j = rec.joints[m.topic]
            j.t_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            if not j.names:
                j.names = list(msg.name)
            j.position.append(list(msg.position))
            j.velocity.append(list(msg.velocity))
            j.effort.append(list(msg.effort))
    return rec


class _Resampled:
    """The recording on the odometry's time base (sorted by stamp, repeated stamps dropped):
    ``t`` [s from the first odometry stamp], ``od`` (N, 4): x, y, vx, yaw rate; other topics'
    fields interpolated onto ``t``."""

    def __init__(self, rec: _Recorded) -> None:
        t_ns = np.asarray(rec.odom_t_ns, dtype=np.int64)
        order = np.argsort(t_ns, kind="stable")
        t_ns = t_ns[order]
        keep = np.concatenate([[True], np.diff(t_ns) > 0])
        idx = order[keep]
        t_ns = t_ns[keep]
        self.t0_ns = t_ns[0]
        self.t = (t_ns - t_ns[0]) / 1e9
        self.od = np.asarray(rec.odom, dtype=float)[idx]
        self.rec = rec

    def field_of(self, topic: T.Topic, fname: str, channels: Sequence[str]) -> np.ndarray | None:
        """(N, len(channels)) of a JointState field, or None if not recorded."""
        j = self.rec.joints[topic.name]
        if not j.t_ns:
            return None
        rows = getattr(j, fname)
        try:
            cols = [j.names.index(c) for c in channels]
            arr = np.asarray([[r[c] for c in cols] for r in rows], dtype=float)
        except (ValueError, IndexError):
            return None
        jt = (np.asarray(j.t_ns, dtype=np.int64) - self.t0_ns) / 1e9
        return np.stack([np.interp(self.t, jt, arr[:, c]) for c in range(arr.shape[1])], axis=1)

    def wheels(self, topic: T.Topic, fname: str) -> np.ndarray | None:
        return self.field_of(topic, fname, WHEELS)

    def latest_wheels(self, topic: T.Topic, fname: str) -> np.ndarray | None:
        """(N, 4) of a JointState field per wheel, the latest message stamped at or before each
        sample (a command, not a signal to interpolate: between +1 and -1 there is no 0);
        None if not recorded; before the first message, the first."""
        j = self.rec.joints[topic.name]
        if not j.t_ns:
            return None
        try:
            cols = [j.names.index(c) for c in WHEELS]
            arr = np.asarray([[r[c] for c in cols] for r in getattr(j, fname)], dtype=float)
        except (ValueError, IndexError):
            return None
        jt = np.asarray(j.t_ns, dtype=np.int64) - self.t0_ns
        order = np.argsort(jt, kind="stable")
        k = np.searchsorted(jt[order], np.round(self.t * 1e9).astype(np.int64), side="right") - 1
        return arr[order][np.clip(k, 0, None)]

    def power(self, name: str) -> np.ndarray | None:
        """One /plant/powertrain channel, (N,); under its old name in older recordings."""
        arr = self.field_of(T.PLANT_POWERTRAIN, "position", [name])
        if arr is None and name in OLD_POWERTRAIN_NAMES:
            arr = self.field_of(T.PLANT_POWERTRAIN, "position", [OLD_POWERTRAIN_NAMES[name]])
        return None if arr is None else arr[:, 0]

    def bcu_status(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """`latest_status_at` of the recorded BCU_Status frames (by their log time)."""
        st = self.rec.bcu_status
        stamps = (np.asarray([a[0] for a in st], dtype=np.int64) - self.t0_ns) / 1e9
        return latest_status_at(self.t, stamps, [a[1] for a in st])


def _driver_inputs(rs: _Resampled, path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """(pedal, steer_rad): the plant's record of them, else the driver's /io/pedal."""
    pedal = rs.power("pedal")
    steer = rs.power("steer_rad")
    driver = rs.field_of(T.IO_PEDAL, "position", DRIVER_CHANNELS)
    if driver is not None:
        pedal = driver[:, 0] if pedal is None else pedal
        steer = driver[:, 1] if steer is None else steer
    if pedal is None:
        raise McapFileError(
            f"{path}: no pedal recorded ({T.PLANT_POWERTRAIN.name} or {T.IO_PEDAL.name})"
        )
    return pedal, steer if steer is not None else np.zeros_like(rs.t)


def _per_wheel(rs: _Resampled, pattern: str) -> np.ndarray | None:
    """(N, 4) of the /plant/powertrain channels ``pattern.format(w)``, or None if not recorded."""
    cols = [rs.power(pattern.format(w)) for w in WHEELS]
    return np.stack(cols, axis=1) if all(c is not None for c in cols) else None


def _soc(rs: _Resampled) -> np.ndarray | None:
    soc = rs.power("battery_soc")
    if soc is not None and np.nanmax(soc) > 1.5:  # recorded in percent
        soc = soc / 100.0
    return soc


def series_from_mcap(path: str | os.PathLike, report: Any = None) -> RunSeries:
    """Build a `RunSeries` from a recording's ground truth; raises McapFileError naming what is
    missing. Reads a truncated file up to its last complete chunk; pass a
    `reader.ReadReport` as ``report`` to learn whether it was cut."""
    from ebus_sim.recording.reader import ReadReport, ebus_metadata

    rep = report if report is not None else ReadReport(str(path))
    rec = _read_recording(path, rep)
    if len(rec.odom_t_ns) < 2:
        raise McapFileError(f"{path}: fewer than 2 {T.PLANT_ODOM.name} messages: not a run")
    rs = _Resampled(rec)
    t, od = rs.t, rs.od
    wheel_speed = rs.wheels(T.PLANT_WHEELS, "velocity")
    if wheel_speed is None:
        raise McapFileError(f"{path}: no {T.PLANT_WHEELS.name} messages with wheels {WHEELS}")
    slip = rs.wheels(T.PLANT_TYRES, "position")
    if slip is None:  # truth only: no slip rebuilt from wheel speeds and a radius parameter
        raise McapFileError(f"{path}: no tyre slip recorded ({T.PLANT_TYRES.name})")
    meta = ebus_metadata(rep)
    params = meta.get("parameters") if isinstance(meta.get("parameters"), Mapping) else {}
    pedal, steer = _driver_inputs(rs, path)
    lam = _find_key(params, ("lambda_star", "slip_target"), "bcu")
    bcu_abs, bcu_lamp = rs.bcu_status()
    return RunSeries(
        t_s=t,
        vx_mps=od[:, 2],
        x_m=od[:, 0],
        y_m=od[:, 1],
        yaw_rate_rad_s=od[:, 3],
        wheel_speed_rad_s=wheel_speed,
        slip=slip,
        brake_torque_nm=_or_zero(rs.wheels(T.PLANT_WHEELS, "effort"), t.size),
        pedal=pedal,
        steer_rad=steer,
        pneumatic_torque_nm=rs.wheels(T.PLANT_BRAKES, "velocity"),
        motor_brake_torque_nm=rs.wheels(T.PLANT_BRAKES, "effort"),
        chamber_pressure_pa=rs.wheels(T.PLANT_BRAKES, "position"),
        motor_torque_nm=rs.power("motor_torque_nm"),
        battery_discharge_power_w=rs.power("battery_discharge_power_w"),
        battery_net_discharge_energy_j=rs.power("battery_net_discharge_energy_j"),
        soc=_soc(rs),
        mu_peak=_per_wheel(rs, "mu_peak_{}"),
        slip_opt=_per_wheel(rs, "slip_opt_{}"),
        applied_brake_torque_nm=_per_wheel(rs, "applied_brake_torque_{}_nm"),
        normal_load_n=rs.wheels(T.PLANT_TYRES, "effort"),
        lambda_star=float(lam) if isinstance(lam, int | float) else None,
        strategy=str(meta.get("strategy", "")),
        scenario=_scenario_name(meta.get("scenario", ""), str(path)),
        reservoir_pressure_pa=rs.power("reservoir_pressure_pa"),
        air_used_nl=rs.power("air_used_nl"),
        reservoir_free_air_nl=rs.power("reservoir_free_air_nl"),
        valve_cmd=rs.latest_wheels(T.IO_VALVE_CMD, "position"),
        bcu_abs_active=bcu_abs,
        bcu_abs_warning=bcu_lamp,
        parameters=params or None,
        plant_params=_plant_params(params),
    )


def _plant_params(params: Mapping[str, Any]) -> Any:
    """The run's plant calibration (PlantParams) from its recorded parameters, read once here;
    None when they are not recorded or do not load (the metrics then say why)."""
    plant = params.get("plant")
    if not isinstance(plant, Mapping):
        return None
    from ebus_msgs_py.params import ParameterError
    from ebus_plant.scenario_wiring import plant_calibration_of

    try:
        return plant_calibration_of(plant)
    except ParameterError:
        return None


def _or_zero(arr: np.ndarray | None, n: int) -> np.ndarray:
    return np.zeros((n, 4)) if arr is None else arr


def _scenario_name(yaml_text: str, path: str) -> str:
    """The scenario's ``name`` from its YAML text, else the recording's file stem."""
    import yaml

    try:
        doc = yaml.safe_load(yaml_text) if yaml_text else None
    except yaml.YAMLError:
        doc = None
    if isinstance(doc, Mapping) and doc.get("name"):
        return str(doc["name"])
    return os.path.splitext(os.path.basename(path))[0]
