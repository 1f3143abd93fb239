"""Run metrics (DESIGN section 6 keys, SI units) from a recording or from in-memory series.

Input is a `RunSeries`: one run's time series on a common time base. The batch engine builds it
directly; `series_from_mcap` builds it from a recording's ground truth (/plant/odom,
/plant/wheels, /plant/tyres, /plant/brakes, /plant/powertrain) and the BCU's CAN status (ABS
flags per wheel). `compute_metrics(series)` returns a flat JSON-ready dict; a metric that cannot
be computed is ``None`` and ``notes[key]`` says why.

Definitions (all times from the recording's simulated clock):
- brake onset: the first sample with pedal > 0; ``v0`` is the speed there. Resolution: one
  sample.
- standstill: longitudinal speed <= ``standstill_mps``; the crossing time is interpolated.
- stopping_distance_m / stopping_time_s: path length / time from brake onset to standstill.
- mfdd_mps2: UN R13 (Annex 4) mean fully developed deceleration
  MFDD = (v_b^2 - v_e^2) / (25.92 (s_e - s_b)) [m/s^2] with v in km/h and s in m, v_b = 0.8 v0,
  v_e = 0.1 v0, s the distance travelled; 25.92 = 2 * 3.6^2, so in SI it is
  (v_b^2 - v_e^2) / (2 (s_e - s_b)).
- z_al: UN R13 Annex 13 braking rate with ABS, z_AL = 0.849 / t_m, t_m the time [s] to slow
  from 45 to 15 km/h (0.849 = (45 - 15) / 3.6 / 9.81). One run here (R13 averages three).
- epsilon: adhesion utilisation z_al / k, with k the road's peak friction under the wheels
  (mean of the per-wheel peak mu between the 45 and 15 km/h crossings; on a uniform road it is
  the surface's peak mu; on split mu it is the mean of the two sides).
- regen_energy_j: net energy into the battery at its terminals over the run, sign kept:
  positive = charged; negative = the motor drove more than it recovered. From a recording: the
  integral of -battery_power_w of /plant/powertrain (wire convention V * I, positive =
  discharging) at the recorded rate, or -delta of a ``battery_terminal_energy_j`` channel if
  the recording has one.
- max_slip: per wheel, max slip while v_x > ``slip_min_speed_mps`` (15 km/h, the R13 lock
  threshold: near standstill slip is ill-conditioned and an ABS lets the wheels stop; ours
  switches off below 9 km/h).
- slip_rms: RMS of (slip - lambda*) over the wheel-samples where that wheel's ABS is active
  (BCU_Status flags); when the recording has no ABS flags, where slip > ``abs_slip_threshold``;
  both only while v_x > ``slip_min_speed_mps``. ``slip_rms_source`` says which.
- wheel_lock_s: time with any wheel locked while v_x > 15 km/h; locked: omega r < 0.05 v_x
  (equivalently slip > 0.95, used when the wheel radius is unknown).
- yaw_rate_max_rps, lateral_offset_m (max |y|, start at y = 0), steering_max_deg: maxima of the
  absolute values after brake onset.
- abs_active_s: time with any wheel's ABS active.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ebus_msgs_py.topics import DRIVER_CHANNELS, WHEELS

G_MPS2 = 9.81  # UN R13 uses g = 9.81 m/s^2
KMH = 1.0 / 3.6  # m/s per km/h

#: The DESIGN section 6 keys every metrics dict holds (more keys may follow).
METRIC_KEYS = (
    "stopping_distance_m",
    "stopping_time_s",
    "mfdd_mps2",
    "z_al",
    "epsilon",
    "regen_energy_j",
    "max_slip",
    "slip_rms",
    "wheel_lock_s",
    "yaw_rate_max_rps",
    "lateral_offset_m",
    "steering_max_deg",
    "abs_active_s",
    "strategy",
    "scenario",
)


@dataclass(frozen=True)
class MetricParams:
    """Thresholds of the metric definitions (module docstring), SI."""

    standstill_mps: float = 0.05
    lock_ratio: float = 0.05  # locked: omega r < lock_ratio * v_x
    lock_min_speed_mps: float = 15.0 * KMH  # DESIGN: lock counted above 15 km/h
    slip_min_speed_mps: float = 15.0 * KMH  # slip statistics only above (as the lock rule)
    abs_slip_threshold: float = 0.05  # ABS-active stand-in when no flag is recorded
    mfdd_vb_ratio: float = 0.8  # UN R13 Annex 4
    mfdd_ve_ratio: float = 0.1
    r13_v_high_mps: float = 45.0 * KMH  # UN R13 Annex 13
    r13_v_low_mps: float = 15.0 * KMH
    r13_constant_s: float = 0.849


@dataclass(frozen=True, eq=False)
class RunSeries:
    """One run's time series on a common time base, SI units.

    Shapes: ``(N,)`` per sample, ``(N, 4)`` per wheel in WHEELS order (fl, fr, rl, rr).
    Signs: slip positive in braking; brake torques positive = braking; motor shaft torque
    positive = driving (negative = regen); battery power positive = into the battery
    (charging); regen energy cumulative from the start of the run, positive = into the battery.
    Optional series are None when not available; the metrics that need them are then None.
    """

    t_s: np.ndarray
    vx_mps: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rate_rps: np.ndarray
    wheel_speed_rad_s: np.ndarray
    slip: np.ndarray
    brake_torque_nm: np.ndarray
    pedal: np.ndarray
    steer_rad: np.ndarray
    pneumatic_torque_nm: np.ndarray | None = None
    motor_brake_torque_nm: np.ndarray | None = None
    chamber_pressure_pa: np.ndarray | None = None
    motor_torque_nm: np.ndarray | None = None
    battery_power_w: np.ndarray | None = None
    regen_energy_j: np.ndarray | None = None
    soc: np.ndarray | None = None  # 0..1
    abs_active: np.ndarray | None = None  # (N, 4) bool
    mu_peak: np.ndarray | None = None  # (N, 4) road peak friction under each wheel
    lambda_star: float | np.ndarray | None = None  # target slip: scalar, (N,) or (N, 4)
    wheel_radius_m: float | None = None
    strategy: str = ""
    scenario: str = ""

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

    @property
    def path_m(self) -> np.ndarray:
        """Distance travelled along the path from the first sample."""
        step = np.hypot(np.diff(self.x_m), np.diff(self.y_m))
        return np.concatenate([[0.0], np.cumsum(step)])


# ---------------------------------------------------------------------------------------------
# helpers


def _crossing(t: np.ndarray, v: np.ndarray, level: float, start: int) -> float | None:
    """First time at or after index ``start`` where v falls to ``level`` (linear interpolation)."""
    below = np.nonzero(v[start:] <= level)[0]
    if below.size == 0:
        return None
    i = start + int(below[0])
    if i == start:
        return float(t[i])
    t0, t1, v0, v1 = t[i - 1], t[i], v[i - 1], v[i]
    return float(t0 + (v0 - level) * (t1 - t0) / (v0 - v1))


def _duration(mask: np.ndarray, t: np.ndarray) -> float:
    """Time during which ``mask`` holds: each sample counts until the next one."""
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    return float(np.sum(dt[mask]))


def _as_wheels(v: float | np.ndarray, n: int) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    if arr.ndim == 0:
        return np.full((n, 4), float(arr))
    if arr.ndim == 1:
        return np.repeat(arr[:, None], 4, axis=1)
    return arr


def _num(v: float | None) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


# ---------------------------------------------------------------------------------------------
# metrics


def compute_metrics(run: RunSeries, params: MetricParams | None = None) -> dict[str, Any]:
    """The metrics dict of one run (module docstring for the definitions)."""
    p = params or MetricParams()
    t = np.asarray(run.t_s, dtype=float)
    v = np.asarray(run.vx_mps, dtype=float)
    n = t.size
    s = run.path_m
    notes: dict[str, str] = {}
    out: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    out["strategy"] = run.strategy
    out["scenario"] = run.scenario

    on = np.nonzero(np.asarray(run.pedal) > 0)[0]
    onset = int(on[0]) if on.size else None
    t_b = float(t[onset]) if onset is not None else None
    v0 = float(v[onset]) if onset is not None else None
    out["brake_onset_s"] = t_b
    out["v0_mps"] = v0
    after = np.zeros(n, dtype=bool)
    if onset is not None:
        after[onset:] = True

    def s_at(time: float) -> float:
        return float(np.interp(time, t, s))

    # stopping
    t_stop = None
    if onset is None:
        for k in ("stopping_distance_m", "stopping_time_s", "mfdd_mps2", "z_al", "epsilon"):
            notes[k] = "no brake application (pedal stays 0)"
    else:
        t_stop = _crossing(t, v, p.standstill_mps, onset)
        if t_stop is None:
            notes["stopping_distance_m"] = notes["stopping_time_s"] = (
                f"no standstill (v <= {p.standstill_mps} m/s) before the end of the run"
            )
        else:
            out["stopping_time_s"] = t_stop - t_b
            out["stopping_distance_m"] = s_at(t_stop) - s_at(t_b)
    out["stopped"] = t_stop is not None

    # MFDD (UN R13 Annex 4)
    if onset is not None:
        v_b, v_e = p.mfdd_vb_ratio * v0, p.mfdd_ve_ratio * v0
        tb_ = _crossing(t, v, v_b, onset)
        te_ = _crossing(t, v, v_e, onset)
        if v0 <= 0:
            notes["mfdd_mps2"] = "zero speed at brake onset"
        elif tb_ is None or te_ is None or s_at(te_) <= s_at(tb_):
            notes["mfdd_mps2"] = f"speed never fell to 0.1 v0 = {v_e / KMH:.1f} km/h"
        else:
            v_b_kmh, v_e_kmh = v_b / KMH, v_e / KMH
            out["mfdd_mps2"] = (v_b_kmh**2 - v_e_kmh**2) / (25.92 * (s_at(te_) - s_at(tb_)))

    # z_AL and epsilon (UN R13 Annex 13)
    if onset is not None:
        if v0 < p.r13_v_high_mps:
            notes["z_al"] = notes["epsilon"] = (
                f"speed at brake onset {v0 / KMH:.1f} km/h is below 45 km/h"
            )
        else:
            t45 = _crossing(t, v, p.r13_v_high_mps, onset)
            t15 = _crossing(t, v, p.r13_v_low_mps, onset)
            if t45 is None or t15 is None or t15 <= t45:
                notes["z_al"] = notes["epsilon"] = "speed never fell from 45 to 15 km/h"
            else:
                z = p.r13_constant_s / (t15 - t45)
                out["z_al"] = z
                if run.mu_peak is None:
                    notes["epsilon"] = "road peak friction not recorded"
                else:
                    window = (t >= t45) & (t <= t15)
                    if not window.any():
                        window = np.abs(t - t45) == np.min(np.abs(t - t45))
                    k = float(np.mean(np.asarray(run.mu_peak)[window]))
                    out["k_road"] = k
                    out["epsilon"] = z / k if k > 0 else None

    # energy
    if run.regen_energy_j is not None:
        e = np.asarray(run.regen_energy_j, dtype=float)
        out["regen_energy_j"] = float(e[-1] - e[0])
    elif run.battery_power_w is not None:
        out["regen_energy_j"] = float(np.trapezoid(run.battery_power_w, t))
    else:
        notes["regen_energy_j"] = "no battery power or energy recorded"

    # slip
    slip = np.asarray(run.slip, dtype=float)
    moving = v > p.slip_min_speed_mps
    out["max_slip"] = {
        w: (_num(np.max(slip[moving, j])) if moving.any() else None) for j, w in enumerate(WHEELS)
    }
    if run.abs_active is not None:
        active = np.asarray(run.abs_active, dtype=bool)
        out["slip_rms_source"] = "abs_flag"
    else:
        active = slip > p.abs_slip_threshold
        out["slip_rms_source"] = f"slip>{p.abs_slip_threshold:g}"
    active = active & moving[:, None]
    if run.lambda_star is None:
        notes["slip_rms"] = "lambda* unknown (no lambda_star or bcu.slip_target parameter)"
        out["slip_rms_per_wheel"] = dict.fromkeys(WHEELS)
    else:
        out["lambda_star"] = float(run.lambda_star) if np.ndim(run.lambda_star) == 0 else "series"
        err = slip - _as_wheels(run.lambda_star, n)
        out["slip_rms"] = _num(np.sqrt(np.mean(err[active] ** 2))) if active.any() else None
        if not active.any():
            notes["slip_rms"] = "ABS never active above the minimum speed"
        out["slip_rms_per_wheel"] = {
            w: (_num(np.sqrt(np.mean(err[active[:, j], j] ** 2))) if active[:, j].any() else None)
            for j, w in enumerate(WHEELS)
        }

    # wheel lock
    if run.wheel_radius_m:
        wheel_v = np.asarray(run.wheel_speed_rad_s, dtype=float) * run.wheel_radius_m
        locked = wheel_v < p.lock_ratio * v[:, None]
    else:
        locked = slip > 1.0 - p.lock_ratio
    lock_any = locked.any(axis=1) & (v > p.lock_min_speed_mps)
    out["wheel_lock_s"] = _duration(lock_any, t)
    out["wheel_lock_s_per_wheel"] = {
        w: _duration(locked[:, j] & (v > p.lock_min_speed_mps), t) for j, w in enumerate(WHEELS)
    }

    # stability
    window = after if onset is not None else np.ones(n, dtype=bool)
    out["yaw_rate_max_rps"] = float(np.max(np.abs(run.yaw_rate_rps[window])))
    out["lateral_offset_m"] = float(np.max(np.abs(run.y_m[window])))
    out["lateral_offset_final_m"] = float(run.y_m[-1])
    out["steering_max_deg"] = float(np.degrees(np.max(np.abs(run.steer_rad[window]))))

    if run.abs_active is not None:
        out["abs_active_s"] = _duration(np.asarray(run.abs_active, dtype=bool).any(axis=1), t)
    else:
        notes["abs_active_s"] = "no ABS flags recorded"

    out["duration_s"] = float(t[-1] - t[0])
    out["notes"] = notes
    return out


def write_metrics_json(metrics: Mapping[str, Any], path: str | os.PathLike) -> None:
    """Metrics as strict JSON (no NaN: missing values are null, see ``notes``)."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(metrics, fh, indent=2, sort_keys=False, allow_nan=False)
        fh.write("\n")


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


@dataclass
class _Joint:
    t_ns: list[int] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    position: list[list[float]] = field(default_factory=list)
    velocity: list[list[float]] = field(default_factory=list)
    effort: list[list[float]] = field(default_factory=list)


def series_from_mcap(path: str | os.PathLike, report: Any = None) -> RunSeries:
    """Build a `RunSeries` from a recording's ground truth; raises McapFileError naming what is
    missing. Reads a truncated file up to its last complete chunk; pass a
    `mcap_io.ReadReport` as ``report`` to learn whether it was cut."""
    from ebus_msgs_py import topics as T
    from ebus_msgs_py.can import matrix, unpack_can_frames
    from ebus_sim.mcap_io import McapFileError, ReadReport, ebus_metadata, iter_messages

    wanted = [
        T.PLANT_ODOM,
        T.PLANT_WHEELS,
        T.PLANT_TYRES,
        T.PLANT_BRAKES,
        T.PLANT_POWERTRAIN,
        T.IO_PEDAL,
        T.CAN_BCU,
    ]
    rep = report if report is not None else ReadReport(str(path))
    odom_t: list[int] = []
    odom: list[tuple[float, float, float, float]] = []
    joints: dict[str, _Joint] = {t.name: _Joint() for t in wanted}
    abs_flags: list[tuple[int, tuple[bool, ...]]] = []
    can = matrix()
    status_id = can.frame("BCU_Status").frame_id
    for m in iter_messages(path, [t.name for t in wanted], report=rep):
        msg = m.decoded
        if m.topic == T.PLANT_ODOM.name:
            odom_t.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            odom.append(
                (
                    msg.pose.pose.position.x,
                    msg.pose.pose.position.y,
                    msg.twist.twist.linear.x,
                    msg.twist.twist.angular.z,
                )
            )
        elif m.topic == T.CAN_BCU.name:
            for fid, data in unpack_can_frames(bytes(msg.data)):
                if fid == status_id:
                    _, values = can.decode(fid, data)
                    flags = tuple(bool(values[f"AbsActive{w.upper()}"]) for w in WHEELS)
                    abs_flags.append((m.log_time_ns, flags))
        else:
            j = joints[m.topic]
            j.t_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            if not j.names:
                j.names = list(msg.name)
            j.position.append(list(msg.position))
            j.velocity.append(list(msg.velocity))
            j.effort.append(list(msg.effort))
    if len(odom_t) < 2:
        raise McapFileError(f"{path}: fewer than 2 {T.PLANT_ODOM.name} messages: not a run")
    t_ns = np.asarray(odom_t, dtype=np.int64)
    order = np.argsort(t_ns, kind="stable")
    t_ns = t_ns[order]
    keep = np.concatenate([[True], np.diff(t_ns) > 0])
    idx = order[keep]
    t_ns = t_ns[keep]
    t = (t_ns - t_ns[0]) / 1e9
    od = np.asarray(odom, dtype=float)[idx]

    def field_of(topic: T.Topic, fname: str, channels: Sequence[str]) -> np.ndarray | None:
        j = joints[topic.name]
        if not j.t_ns:
            return None
        rows = getattr(j, fname)
        try:
            cols = [j.names.index(c) for c in channels]
            arr = np.asarray([[r[c] for c in cols] for r in rows], dtype=float)
        except (ValueError, IndexError):
            return None
        jt = (np.asarray(j.t_ns, dtype=np.int64) - t_ns[0]) / 1e9
        return np.stack([np.interp(t, jt, arr[:, c]) for c in range(arr.shape[1])], axis=1)

    def wheels(topic: T.Topic, fname: str) -> np.ndarray | None:
        return field_of(topic, fname, WHEELS)

    def power(name: str) -> np.ndarray | None:
        arr = field_of(T.PLANT_POWERTRAIN, "position", [name])
        return None if arr is None else arr[:, 0]

    wheel_speed = wheels(T.PLANT_WHEELS, "velocity")
    if wheel_speed is None:
        raise McapFileError(f"{path}: no {T.PLANT_WHEELS.name} messages with wheels {WHEELS}")
    slip = wheels(T.PLANT_TYRES, "position")
    meta = ebus_metadata(rep)
    params = meta.get("parameters") if isinstance(meta.get("parameters"), Mapping) else {}
    radius = _find_key(params, ("wheel_radius_m", "radius_m"), "plant")
    if slip is None:
        if radius is None:
            raise McapFileError(f"{path}: no tyre slip recorded and no wheel radius parameter")
        slip = 1.0 - wheel_speed * float(radius) / np.maximum(od[:, 2:3], 0.1)

    pedal = power("pedal")
    steer = power("steer_rad")
    driver = field_of(T.IO_PEDAL, "position", DRIVER_CHANNELS)
    if driver is not None:
        pedal = driver[:, 0] if pedal is None else pedal
        steer = driver[:, 1] if steer is None else steer
    if pedal is None:
        raise McapFileError(
            f"{path}: no pedal recorded ({T.PLANT_POWERTRAIN.name} or {T.IO_PEDAL.name})"
        )

    abs_active = None
    if abs_flags:
        ft = (np.asarray([a[0] for a in abs_flags], dtype=np.int64) - t_ns[0]) / 1e9
        fl = np.asarray([a[1] for a in abs_flags], dtype=bool)
        k = np.searchsorted(ft, t, side="right") - 1
        abs_active = np.where(k[:, None] >= 0, fl[np.clip(k, 0, None)], False)

    # On the wire battery_power_w is V * I, positive = discharging (the plant's convention);
    # RunSeries counts into the battery. The plant's regen_energy_j is the charged part only, so
    # the net energy in comes from a net terminal-energy channel if recorded, else from power.
    wire_power = power("battery_power_w")
    battery_in = None if wire_power is None else -wire_power
    terminal = power("battery_terminal_energy_j")
    if terminal is not None:
        energy_in = -(terminal - terminal[0])
    elif battery_in is not None:
        steps = 0.5 * (battery_in[1:] + battery_in[:-1]) * np.diff(t)
        energy_in = np.concatenate([[0.0], np.cumsum(steps)])
    else:
        energy_in = None
    mu = [power(f"mu_peak_{w}") for w in WHEELS]
    mu_peak = np.stack(mu, axis=1) if all(m is not None for m in mu) else None
    soc = power("battery_soc")
    if soc is not None and np.nanmax(soc) > 1.5:  # recorded in percent
        soc = soc / 100.0
    lam = _find_key(params, ("lambda_star", "slip_target"), "bcu")
    scenario_name = _scenario_name(meta.get("scenario", ""), str(path))
    return RunSeries(
        t_s=t,
        vx_mps=od[:, 2],
        x_m=od[:, 0],
        y_m=od[:, 1],
        yaw_rate_rps=od[:, 3],
        wheel_speed_rad_s=wheel_speed,
        slip=slip,
        brake_torque_nm=_or_zero(wheels(T.PLANT_WHEELS, "effort"), t.size),
        pedal=pedal,
        steer_rad=steer if steer is not None else np.zeros_like(t),
        pneumatic_torque_nm=wheels(T.PLANT_BRAKES, "velocity"),
        motor_brake_torque_nm=wheels(T.PLANT_BRAKES, "effort"),
        chamber_pressure_pa=wheels(T.PLANT_BRAKES, "position"),
        motor_torque_nm=power("motor_torque_nm"),
        battery_power_w=battery_in,
        regen_energy_j=energy_in,
        soc=soc,
        abs_active=abs_active,
        mu_peak=mu_peak,
        lambda_star=float(lam) if isinstance(lam, int | float) else None,
        wheel_radius_m=float(radius) if isinstance(radius, int | float) else None,
        strategy=str(meta.get("strategy", "")),
        scenario=scenario_name,
    )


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


def metrics_from_mcap(
    path: str | os.PathLike, params: MetricParams | None = None
) -> dict[str, Any]:
    """`compute_metrics` of a recording (plus ``source``: the file)."""
    run = series_from_mcap(path)
    out = compute_metrics(run, params)
    out["source"] = str(path)
    return out
