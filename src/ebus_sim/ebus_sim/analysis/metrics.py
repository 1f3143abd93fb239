"""Run metrics (SI units) from a recording or from in-memory series.

Input is a `RunSeries`: one run's time series on a common time base, built alike by the batch
engine and by `series.series_from_mcap` from a recording. `compute_metrics(series)` returns a
flat JSON-ready dict; a metric that cannot be computed is ``None`` and ``notes[key]`` says why.

Ground truth only: every metric is computed from the plant's truth (the /plant/* topics), never
from an ECU's calibration or a CAN frame, so it judges every strategy alike and both engines
give it from the same numbers; the BCU's own view is kept apart, in the metrics named
``bcu_*``. Every metric's definition, threshold and source: docs/METRICS.md (keep it in step
with the code below; thresholds are `MetricParams`).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ebus_msgs_py import topics as T
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_INFLATE
from ebus_msgs_py.topics import WHEELS
from ebus_sim.analysis.series import RunSeries, series_from_mcap

G_MPS2 = 9.81  # UN R13 uses g = 9.81 m/s^2
KMH = 1.0 / 3.6  # m/s per km/h

#: The keys every metrics dict holds (more keys follow: `compute_metrics`; docs/METRICS.md).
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
    "yaw_rate_max_rad_s",
    "lateral_offset_m",
    "steering_max_deg",
    "abs_active_s",
    "strategy",
    "scenario",
)


@dataclass(frozen=True)
class MetricParams:
    """Thresholds of the metric definitions (module docstring), SI."""

    standstill_mps: float = 0.05  # assumed: below it the bus stands
    lock_ratio: float = 0.05  # locked: slip > 1 - lock_ratio (omega r < 0.05 v_x; assumed)
    lock_min_speed_mps: float = 15.0 * KMH  # UN R13 Annex 13: a lock counts above 15 km/h
    slip_min_speed_mps: float = 15.0 * KMH  # slip statistics only above (as the lock rule)
    deep_slip_ratio: float = 2.0  # deep slip: slip > 2 slip_opt (issue 11)
    abs_release_ratio: float = 0.10  # released: applied torque 10 % below its peak (assumed)
    # A release is anti-lock when the slip passed 0.3 slip_opt (assumed, between what the
    # shipped set shows: brake-blending dips of normal_regen_stop_50_laden reach at most 0.21
    # slip_opt, the first anti-lock release of any strategy on dry / wet / snow / ice at least
    # 0.41 slip_opt (friction_only's, which releases on wheel deceleration early)).
    abs_release_slip_ratio: float = 0.3
    abs_exit_s: float = 0.5  # under anti-lock control until 0.5 s after a release (assumed)
    mfdd_vb_ratio: float = 0.8  # UN R13 Annex 4
    mfdd_ve_ratio: float = 0.1
    r13_v_high_mps: float = 45.0 * KMH  # UN R13 Annex 13
    r13_v_low_mps: float = 15.0 * KMH
    r13_constant_s: float = 0.849
    # regen_share only against a potential of at least 1 kJ (assumed: an emergency stop from
    # 40 km/h has a potential of hundreds of kJ; a run without braking a few J of trace noise)
    regen_share_min_potential_j: float = 1000.0
    # An ABS cycle is a pressure release deeper than this (assumed: 1 bar, about a quarter of a
    # locking pressure on wet asphalt, above the 25-50 kPa steps one valve pulse makes; issue 26)
    abs_cycle_release_pa: float = 100e3
    rise_tolerance_pa: float = 1.0  # a pressure "never rises" within this (float rounding)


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


def _longest_period(mask: np.ndarray, t: np.ndarray) -> float:
    """The longest unbroken stretch during which ``mask`` holds (samples counted as in
    `_duration`), 0 when it never does."""
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    best = run = 0.0
    for on, d in zip(mask, dt, strict=True):
        run = run + d if on else 0.0
        best = max(best, run)
    return float(best)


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


def _per_wheel(mask: np.ndarray, t: np.ndarray) -> dict[str, float]:
    return {w: _duration(mask[:, j], t) for j, w in enumerate(WHEELS)}


def _rms(err: np.ndarray, mask: np.ndarray) -> float | None:
    return _num(np.sqrt(np.mean(err[mask] ** 2))) if mask.any() else None


# ---------------------------------------------------------------------------------------------
# metrics


@dataclass(frozen=True, eq=False)
class _Basis:
    """What every part of `compute_metrics` reads: time, speed, path and the brake onset."""

    t: np.ndarray
    v: np.ndarray
    s: np.ndarray
    pedal: np.ndarray
    onset: int | None  # index of the first sample with pedal > 0
    t_b: float | None  # time there
    v0: float | None  # speed there

    @classmethod
    def of(cls, run: RunSeries) -> _Basis:
        t = np.asarray(run.t_s, dtype=float)
        v = np.asarray(run.vx_mps, dtype=float)
        pedal = np.asarray(run.pedal, dtype=float)
        on = np.nonzero(pedal > 0)[0]
        onset = int(on[0]) if on.size else None
        t_b = float(t[onset]) if onset is not None else None
        v0 = float(v[onset]) if onset is not None else None
        return cls(t, v, run.path_m, pedal, onset, t_b, v0)

    def s_at(self, time: float) -> float:
        return float(np.interp(time, self.t, self.s))

    def after_onset(self) -> np.ndarray:
        """Samples from the brake onset on (all samples when the pedal stays 0)."""
        if self.onset is None:
            return np.ones(self.t.size, dtype=bool)
        after = np.zeros(self.t.size, dtype=bool)
        after[self.onset :] = True
        return after


def _driver_demand_nm(run: RunSeries) -> np.ndarray | None:
    """(N, 4) the brake torque the driver's pedal asks of each wheel, braking positive: the
    pneumatic capacity K_b (P_fv - P_thr)+ at the foot valve's pressure P_fv = min(pedal x
    full-pedal pressure, reservoir), as ``ebus_plant.pneumatics.foot_valve_pressure_pa`` and
    the plant's brake gains as built; None without the run's plant parameters."""
    plant = _RunPlant.of(run).params
    if plant is None:
        return None
    p_fv = np.asarray(run.pedal, dtype=float) * plant.brake_full_pedal_pressure_pa
    if run.reservoir_pressure_pa is not None:
        p_fv = np.minimum(p_fv, np.asarray(run.reservoir_pressure_pa, dtype=float))
    above = np.maximum(p_fv - plant.brake_threshold_pressure_pa, 0.0)
    return above[:, None] * np.asarray(plant.brake_gain_nm_per_pa, dtype=float)[None, :]


def abs_activity(run: RunSeries, params: MetricParams | None = None) -> np.ndarray | None:
    """(N, 4) bool: each wheel under anti-lock control, from the plant's truth (module
    docstring, abs_active_s); None when the applied brake torque or slip_opt is not recorded."""
    if run.applied_brake_torque_nm is None or run.slip_opt is None:
        return None
    p = params or MetricParams()
    t = np.asarray(run.t_s, dtype=float)
    torque = np.asarray(run.applied_brake_torque_nm, dtype=float)
    # slip_opt > 0 on every surface (Surface.lambda_peak); the floor only guards a bad record
    slip_ratio = np.asarray(run.slip, dtype=float) / np.maximum(
        np.asarray(run.slip_opt, dtype=float), 1e-9
    )
    vx = np.asarray(run.vx_mps, dtype=float)
    # near standstill slip is ill-conditioned (a half-shaft ringing at a blending hand-over
    # swings it by 0.3 slip_opt at 5 km/h): only the slip above slip_min_speed_mps judges
    slip_ratio = np.where((vx > p.slip_min_speed_mps)[:, None], slip_ratio, -np.inf)
    applied = np.asarray(run.pedal, dtype=float) > 0
    moving = vx > p.standstill_mps
    keep = 1.0 - p.abs_release_ratio
    # held off: the chamber does not fill and the wheel gets less than the pedal asks
    demand = _driver_demand_nm(run)
    held_off = np.zeros(torque.shape, dtype=bool)
    if demand is not None and run.chamber_pressure_pa is not None:
        pc = np.asarray(run.chamber_pressure_pa, dtype=float)
        not_filling = np.zeros(pc.shape, dtype=bool)
        not_filling[1:] = pc[1:] <= pc[:-1] + p.rise_tolerance_pa
        held_off = not_filling & (torque < keep * demand)
    active = np.zeros(torque.shape, dtype=bool)
    n = t.size
    for j in range(torque.shape[1]):
        peak = 0.0
        i = 0
        while i < n:
            if not applied[i]:
                peak = 0.0  # the next application starts afresh
                i += 1
                continue
            peak = max(peak, torque[i, j])
            if not (moving[i] and (torque[i, j] < keep * peak or held_off[i, j])):
                i += 1
                continue
            start = i  # a release: to its end, while the pedal stays applied and the bus moves
            deepest = slip_ratio[i, j]
            while (
                i + 1 < n
                and applied[i + 1]
                and moving[i + 1]
                and (torque[i + 1, j] < keep * peak or held_off[i + 1, j])
            ):
                i += 1
                deepest = max(deepest, slip_ratio[i, j])
            if deepest > p.abs_release_slip_ratio:
                k = start
                until = t[i] + p.abs_exit_s
                while k < n and t[k] <= until + 1e-12 and applied[k] and moving[k]:
                    active[k, j] = True
                    k += 1
            i += 1
    return active


# Each part below adds its metrics to ``out`` and, for one it cannot compute, the reason to
# ``notes``, in the order of the module docstring (so the dict keeps its key order).


def _stopping(b: _Basis, p: MetricParams, out: dict[str, Any], notes: dict[str, str]) -> None:
    t_stop = None
    if b.onset is None:
        for k in ("stopping_distance_m", "stopping_time_s", "mfdd_mps2", "z_al"):
            notes[k] = "no brake application (pedal stays 0)"
    else:
        t_stop = _crossing(b.t, b.v, p.standstill_mps, b.onset)
        if t_stop is None:
            notes["stopping_distance_m"] = notes["stopping_time_s"] = (
                f"no standstill (v <= {p.standstill_mps} m/s) before the end of the run"
            )
        else:
            out["stopping_time_s"] = t_stop - b.t_b
            out["stopping_distance_m"] = b.s_at(t_stop) - b.s_at(b.t_b)
    out["stopped"] = t_stop is not None


def _mfdd(b: _Basis, p: MetricParams, out: dict[str, Any], notes: dict[str, str]) -> None:
    """UN R13 Annex 4."""
    if b.onset is None:
        return
    v_b, v_e = p.mfdd_vb_ratio * b.v0, p.mfdd_ve_ratio * b.v0
    tb_ = _crossing(b.t, b.v, v_b, b.onset)
    te_ = _crossing(b.t, b.v, v_e, b.onset)
    if b.v0 <= 0:
        notes["mfdd_mps2"] = "zero speed at brake onset"
    elif tb_ is None or te_ is None or b.s_at(te_) <= b.s_at(tb_):
        notes["mfdd_mps2"] = f"speed never fell to 0.1 v0 = {v_e / KMH:.1f} km/h"
    else:
        v_b_kmh, v_e_kmh = v_b / KMH, v_e / KMH
        out["mfdd_mps2"] = (v_b_kmh**2 - v_e_kmh**2) / (25.92 * (b.s_at(te_) - b.s_at(tb_)))


_ADHESION_KEYS = ("z_al", "k_road", "epsilon_peak", "k_m", "epsilon")


def _adhesion(
    run: RunSeries,
    b: _Basis,
    p: MetricParams,
    plant: _RunPlant,
    out: dict[str, Any],
    notes: dict[str, str],
) -> None:
    """z_AL, k_road, epsilon_peak, k_m and epsilon (UN R13 Annex 13)."""
    for k in _ADHESION_KEYS:
        out[k] = None
    if b.onset is None:
        why = "no brake application (pedal stays 0)"
    elif b.v0 < p.r13_v_high_mps:
        why = f"speed at brake onset {b.v0 / KMH:.1f} km/h is below 45 km/h"
    else:
        why = None
        t45 = _crossing(b.t, b.v, p.r13_v_high_mps, b.onset)
        t15 = _crossing(b.t, b.v, p.r13_v_low_mps, b.onset)
        if t45 is None or t15 is None or t15 <= t45:
            why = "speed never fell from 45 to 15 km/h"
    if why is not None:
        for k in _ADHESION_KEYS:
            notes[k] = why
        return
    z = p.r13_constant_s / (t15 - t45)
    out["z_al"] = z
    if run.mu_peak is None:
        notes["k_road"] = notes["epsilon_peak"] = "road peak friction not recorded"
    else:
        window = (b.t >= t45) & (b.t <= t15)
        if not window.any():
            window = np.abs(b.t - t45) == np.min(np.abs(b.t - t45))
        k = float(np.mean(np.asarray(run.mu_peak)[window]))
        out["k_road"] = k
        out["epsilon_peak"] = z / k if k > 0 else None
    k_m, why = _vehicle_k_m(plant, z)
    if k_m is None:
        notes["k_m"] = notes["epsilon"] = why
    else:
        out["k_m"] = k_m
        out["epsilon"] = z / k_m


@dataclass(frozen=True, eq=False)
class _RunPlant:
    """The run's plant calibration (PlantParams) and road spec, or why they are not known."""

    params: Any = None  # ebus_plant.params.PlantParams
    road: Any = None  # the scenario's road mapping
    why: str = ""

    @classmethod
    def of(cls, run: RunSeries) -> _RunPlant:
        plant = (run.parameters or {}).get("plant")
        if not isinstance(plant, Mapping) or "road" not in plant:
            return cls(why="the run's plant parameters (road, calibration) are not recorded")
        from ebus_msgs_py.params import ParameterError
        from ebus_plant.scenario_wiring import plant_calibration_of

        road = plant["road"]
        road = json.loads(road) if isinstance(road, str) else road
        if run.plant_params is not None:  # the series has it: nothing to load
            return cls(run.plant_params, road)
        try:
            params = plant_calibration_of(plant)
        except ParameterError as exc:  # e.g. a recording made with other parameter names
            return cls(road=road, why=f"the run's plant parameters do not load: {exc}")
        return cls(params, road)


def _vehicle_k_m(plant: _RunPlant, z_al: float) -> tuple[float | None, str]:
    """(k_M at z_AL of this plant on this road per R13 Annex 13 Appendix 2, or None and why)."""
    road = plant.road
    if road is None:
        return None, plant.why
    if not (isinstance(road, Mapping) and set(road) == {"surface"}):
        kind = next(iter(road), "?") if isinstance(road, Mapping) else "?"
        return None, (
            f"k_M (R13 Annex 13 Appendix 2) is determined on one surface; this road is a {kind}"
        )
    if plant.params is None:
        return None, plant.why
    from ebus_sim.config.k_table import lookup_k

    surface = str(road["surface"])
    vk = lookup_k(plant.params, surface)
    if vk is None:
        return None, (
            f"no Appendix 2 k for this plant parameter set on {surface} "
            "(ebus_sim.config.k_table.lookup_k)"
        )
    return float(vk.k_m(z_al)), ""


@dataclass(frozen=True, eq=False)
class RegenPotential:
    """The regen potential of one run, per sample (N,) (module docstring, regen_potential_j).

    Torques are regen magnitudes at the motor shaft (>= 0), powers and energies into the
    battery at its terminals (>= 0).
    """

    motor_speed_rad_s: np.ndarray  # omega_m = max(v_x, 0) i / r: the vehicle's, not a wheel's
    envelope_nm: np.ndarray  # (a) the motor's regen envelope with the battery's charge limit
    tyre_nm: np.ndarray  # (b) the rear axle at the road's peak friction (open differential)
    trace_nm: np.ndarray  # (c) the braking the speed trace needed
    torque_nm: np.ndarray  # T* = min of the three
    charge_limit_w: np.ndarray  # the battery's charge power limit at the sample's SOC
    power_w: np.ndarray  # terminal power T* omega_m eta(T*, omega_m), within the limit
    energy_in_j: np.ndarray  # its time integral from the first sample (trapezoid), cumulative

    @property
    def energy_j(self) -> float:
        return float(self.energy_in_j[-1])


def regen_potential(run: RunSeries, plant: Any) -> RegenPotential:
    """The regen potential of ``run`` for the plant calibration ``plant`` (PlantParams), from
    the plant's own motor, battery and resistance functions; needs the run's SOC, peak friction
    and normal loads (ValueError naming what is missing)."""
    missing = [n for n in ("soc", "mu_peak", "normal_load_n") if getattr(run, n) is None]
    if missing:
        raise ValueError(f"regen potential: RunSeries.{', '.join(missing)} not recorded")
    from ebus_plant.battery import open_circuit_voltage_v, power_limits_w
    from ebus_plant.body import air_drag_n
    from ebus_plant.motor import efficiency, torque_limits_nm
    from ebus_plant.plant import plant_consts
    from ebus_plant.tyre import rolling_resistance_moments_nm

    c = plant_consts(plant)
    r = plant.wheel_radius_m
    i = plant.driveline_ratio
    t = np.asarray(run.t_s, dtype=float)
    v = np.maximum(np.asarray(run.vx_mps, dtype=float), 0.0)  # rolling back earns nothing
    w_m = v * (i / r)
    fz = np.asarray(run.normal_load_n, dtype=float)
    mu = np.asarray(run.mu_peak, dtype=float)
    # (b): equal torque on both rear wheels, so the side with less grip sets it
    tyre = 2.0 * np.minimum(mu[:, 2] * fz[:, 2], mu[:, 3] * fz[:, 3]) * (r / i)
    # (c): m_eq (-dv/dt) less what drag and rolling resistance took, rotating parts included
    # as in the plant's kinetic energy (ebus_plant.plant.kinetic_energy_j)
    spin = 2.0 * (plant.wheel_front_inertia_kg_m2 + plant.wheel_rear_inertia_kg_m2)
    m_eq = plant.vehicle_mass_kg + (spin + plant.motor_inertia_kg_m2 * i * i) / (r * r)
    decel = -np.gradient(np.asarray(run.vx_mps, dtype=float), t)
    rolling = np.sum(rolling_resistance_moments_nm(tuple(fz.T), c.tyre), axis=0) / r
    resist = air_drag_n(v, c.body) + rolling
    trace = np.maximum(m_eq * decel - resist, 0.0) * (r / i)
    soc = np.asarray(run.soc, dtype=float)
    n = t.size
    envelope, torque, p_chg, power = (np.zeros(n) for _ in range(4))
    for k in range(n):
        s = float(soc[k])
        p_c, p_d = power_limits_w(open_circuit_voltage_v(s, c.battery.ocv_table_v), s, c.battery)
        w = float(w_m[k])
        envelope[k] = torque_limits_nm(w, p_c, p_d, c.motor)[0]
        tq = min(envelope[k], tyre[k], trace[k])
        p_chg[k] = p_c
        if tq > 0.0 and w > 0.0:
            torque[k] = tq
            power[k] = min(tq * w * efficiency(tq, w, c.motor), p_c)  # generating: mech * eta
    steps = 0.5 * (power[1:] + power[:-1]) * np.diff(t)
    energy = np.concatenate([[0.0], np.cumsum(steps)])
    return RegenPotential(w_m, envelope, tyre, trace, torque, p_chg, power, energy)


def regen_potential_of(run: RunSeries) -> tuple[RegenPotential | None, str]:
    """(`regen_potential` with the run's own plant parameters, "") or (None, why)."""
    plant = _RunPlant.of(run)
    return _potential(run, plant)


def _potential(run: RunSeries, plant: _RunPlant) -> tuple[RegenPotential | None, str]:
    if plant.params is None:
        return None, plant.why
    missing = {
        "soc": "battery SOC",
        "mu_peak": "road peak friction (mu_peak_*)",
        "normal_load_n": f"tyre normal loads ({T.PLANT_TYRES.name} effort)",
    }
    gone = [what for name, what in missing.items() if getattr(run, name) is None]
    if gone:
        return None, "not recorded: " + ", ".join(gone)
    return regen_potential(run, plant.params), ""


_SPLIT_KEYS = ("regen_pre_abs_j", "regen_abs_j", "regen_post_abs_j")


def _energy(
    run: RunSeries,
    p: MetricParams,
    plant: _RunPlant,
    active: np.ndarray | None,
    out: dict[str, Any],
    notes: dict[str, str],
) -> None:
    """regen_energy_j, its split by ABS phase, regen_potential_j and regen_share."""
    e = run.net_energy_in_j()
    for k in (*_SPLIT_KEYS, "regen_potential_j", "regen_share"):
        out[k] = None
    if e is None:
        for k in ("regen_energy_j", *_SPLIT_KEYS, "regen_share"):
            notes[k] = "no battery power or energy recorded"
    else:
        out["regen_energy_j"] = float(e[-1] - e[0])
        if active is None:
            for k in _SPLIT_KEYS:
                notes[k] = "no truth ABS activity (see abs_active_s)"
        else:
            on = np.nonzero(active.any(axis=1))[0]
            n = e.size
            # ABS from the first truth-active sample to the end of the last one (each sample
            # counts until the next, as in abs_active_s); none: all of it before ABS
            entry = int(on[0]) if on.size else n - 1
            leave = min(int(on[-1]) + 1, n - 1) if on.size else n - 1
            out["regen_pre_abs_j"] = float(e[entry] - e[0])
            out["regen_abs_j"] = float(e[leave] - e[entry])
            out["regen_post_abs_j"] = float(e[-1] - e[leave])
    pot, why = _potential(run, plant)
    if pot is None:
        notes["regen_potential_j"] = notes["regen_share"] = why
        return
    out["regen_potential_j"] = pot.energy_j
    if e is None:
        return
    if pot.energy_j < p.regen_share_min_potential_j:
        notes["regen_share"] = (
            f"regen potential {pot.energy_j:.0f} J is below "
            f"{p.regen_share_min_potential_j:.0f} J (MetricParams.regen_share_min_potential_j)"
        )
    else:
        out["regen_share"] = out["regen_energy_j"] / pot.energy_j


def _slip(
    run: RunSeries,
    b: _Basis,
    p: MetricParams,
    active: np.ndarray | None,
    out: dict[str, Any],
    notes: dict[str, str],
) -> None:
    slip = np.asarray(run.slip, dtype=float)
    moving = b.v > p.slip_min_speed_mps
    out["max_slip"] = {
        w: (_num(np.max(slip[moving, j])) if moving.any() else None) for j, w in enumerate(WHEELS)
    }
    none4 = dict.fromkeys(WHEELS)
    out["slip_rms"], out["slip_rms_per_wheel"] = None, none4
    out["deep_slip_s"], out["deep_slip_s_per_wheel"] = None, none4
    out["slip_target_rms"], out["slip_target_rms_per_wheel"] = None, none4
    if run.slip_opt is None:
        for k in ("slip_rms", "deep_slip_s", "slip_target_rms"):
            notes[k] = "slip of the peak friction (slip_opt_*) not recorded"
        return
    slip_opt = np.asarray(run.slip_opt, dtype=float)
    deep = (slip > p.deep_slip_ratio * slip_opt) & (moving & (b.pedal > 0))[:, None]
    out["deep_slip_s"] = _duration(deep.any(axis=1), b.t)
    out["deep_slip_s_per_wheel"] = _per_wheel(deep, b.t)
    if active is None:
        notes["slip_rms"] = notes["slip_target_rms"] = "no truth ABS activity (see abs_active_s)"
        return
    samples = active & moving[:, None]
    if not samples.any():
        notes["slip_rms"] = notes["slip_target_rms"] = (
            "no wheel under anti-lock control above 15 km/h"
        )
        return
    err = slip - slip_opt
    out["slip_rms"] = _rms(err, samples)
    out["slip_rms_per_wheel"] = {w: _rms(err[:, j], samples[:, j]) for j, w in enumerate(WHEELS)}
    if run.lambda_star is None:
        notes["slip_target_rms"] = "lambda* unknown (no bcu.lambda_star or slip_target parameter)"
        return
    out["lambda_star"] = float(run.lambda_star) if np.ndim(run.lambda_star) == 0 else "series"
    err = slip - _as_wheels(run.lambda_star, b.t.size)
    out["slip_target_rms"] = _rms(err, samples)
    out["slip_target_rms_per_wheel"] = {
        w: _rms(err[:, j], samples[:, j]) for j, w in enumerate(WHEELS)
    }


def _wheel_lock(run: RunSeries, b: _Basis, p: MetricParams, out: dict[str, Any]) -> None:
    fast = b.v > p.lock_min_speed_mps
    locked = (np.asarray(run.slip, dtype=float) > 1.0 - p.lock_ratio) & fast[:, None]
    out["wheel_lock_s"] = _duration(locked.any(axis=1), b.t)
    out["wheel_lock_s_per_wheel"] = _per_wheel(locked, b.t)
    out["wheel_lock_longest_s"] = max(_longest_period(locked[:, i], b.t) for i in range(4))


def _stability(run: RunSeries, b: _Basis, out: dict[str, Any]) -> None:
    window = b.after_onset()
    out["yaw_rate_max_rad_s"] = float(np.max(np.abs(run.yaw_rate_rad_s[window])))
    out["lateral_offset_m"] = float(np.max(np.abs(run.y_m[window])))
    out["lateral_offset_final_m"] = float(run.y_m[-1])
    out["steering_max_deg"] = float(np.degrees(np.max(np.abs(run.steer_rad[window]))))


def _abs_active(
    run: RunSeries,
    b: _Basis,
    active: np.ndarray | None,
    out: dict[str, Any],
    notes: dict[str, str],
) -> None:
    none4 = dict.fromkeys(WHEELS)
    if active is not None:
        out["abs_active_s"] = _duration(active.any(axis=1), b.t)
        out["abs_active_s_per_wheel"] = _per_wheel(active, b.t)
    else:
        out["abs_active_s_per_wheel"] = none4
        notes["abs_active_s"] = "applied brake torque or slip_opt not recorded (plant truth)"
    if run.bcu_abs_active is not None:
        flags = np.asarray(run.bcu_abs_active, dtype=bool)
        out["bcu_abs_active_s"] = _duration(flags.any(axis=1), b.t)
        out["bcu_abs_active_s_per_wheel"] = _per_wheel(flags, b.t)
    else:
        out["bcu_abs_active_s"], out["bcu_abs_active_s_per_wheel"] = None, none4
        notes["bcu_abs_active_s"] = "no BCU_Status frames recorded"
    if run.bcu_abs_warning is not None:
        out["bcu_abs_warning_s"] = _duration(np.asarray(run.bcu_abs_warning, dtype=bool), b.t)
    else:
        out["bcu_abs_warning_s"] = None
        notes["bcu_abs_warning_s"] = "no AbsWarningLamp in the recorded BCU_Status frames"


def _air(run: RunSeries, out: dict[str, Any], notes: dict[str, str]) -> None:
    out["air_used_nl"] = out["reservoir_min_pa"] = out["air_used_share"] = None
    if run.air_used_nl is None or run.reservoir_pressure_pa is None:
        notes["air_used_nl"] = "no air accounting recorded (a recording from before it)"
        return
    used = np.asarray(run.air_used_nl, dtype=float)
    out["air_used_nl"] = float(used[-1] - used[0])
    out["reservoir_min_pa"] = float(np.min(run.reservoir_pressure_pa))
    free = None if run.reservoir_free_air_nl is None else float(run.reservoir_free_air_nl[0])
    if free is None or free <= 0:
        notes["air_used_share"] = "the reservoir's free air at the start is not recorded"
    else:
        out["air_used_share"] = out["air_used_nl"] / free


def _compressor(
    run: RunSeries, plant: _RunPlant, out: dict[str, Any], notes: dict[str, str]
) -> None:
    """compressor_on_s and compressor_recharge_s (module docstring)."""
    out["compressor_on_s"] = out["compressor_recharge_s"] = None
    if run.air_used_nl is None or run.reservoir_free_air_nl is None:
        notes["compressor_on_s"] = notes["compressor_recharge_s"] = (
            "no air accounting recorded (reservoir_free_air_nl, air_used_nl)"
        )
        return
    if plant.params is None:
        notes["compressor_on_s"] = notes["compressor_recharge_s"] = plant.why
        return
    from ebus_plant.pneumatics import pneumatic_consts

    k = pneumatic_consts(plant.params)
    flow_nl_s = k.compressor_mass_flow_kg_s * k.normal_litres_per_kg
    if flow_nl_s <= 0.0:
        notes["compressor_on_s"] = notes["compressor_recharge_s"] = (
            "the compressor delivers no air in this run (brake.compressor_free_air_flow_m3_s)"
        )
        return
    used = np.asarray(run.air_used_nl, dtype=float)
    free = np.asarray(run.reservoir_free_air_nl, dtype=float)
    delivered = (free[-1] - free[0]) + (used[-1] - used[0])
    out["compressor_on_s"] = max(float(delivered), 0.0) / flow_nl_s
    out["compressor_recharge_s"] = float(used[-1] - used[0]) / flow_nl_s


def solenoid_currents(valve_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hold coil, exhaust coil) energised, per sample and wheel, for the valve commands
    (pneumatics.py: hold in hold and exhaust, exhaust in exhaust only)."""
    cmd = np.asarray(valve_cmd)
    return cmd != VALVE_INFLATE, cmd == VALVE_EXHAUST


def _changes(x: np.ndarray) -> np.ndarray:
    """(N, 4) bool: the sample differs from the one before (the first sample: False)."""
    out = np.zeros(x.shape, dtype=bool)
    out[1:] = x[1:] != x[:-1]
    return out


def _wheel_sums(mask: np.ndarray, key: str, out: dict[str, Any], per: str = "_per_wheel") -> None:
    counts = mask.sum(axis=0)
    out[key] = int(counts.sum())
    out[key + per] = {w: int(counts[j]) for j, w in enumerate(WHEELS)}


def _rates(
    events: np.ndarray, active: np.ndarray, t: np.ndarray, key: str, out: dict[str, Any]
) -> None:
    """Events during each wheel's anti-lock control per second of it (module docstring)."""
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    abs_s = (active * dt[:, None]).sum(axis=0)
    n = (events & active).sum(axis=0)
    out[key + "_per_wheel"] = {
        w: (float(n[j] / abs_s[j]) if abs_s[j] > 0 else None) for j, w in enumerate(WHEELS)
    }
    total = float(abs_s.sum())
    out[key] = float(n.sum()) / total if total > 0 else None


def _valve_duty(
    run: RunSeries,
    b: _Basis,
    active: np.ndarray | None,
    out: dict[str, Any],
    notes: dict[str, str],
) -> None:
    """valve_switches, solenoid_switches, exhaust_events, valve_switch_rate_hz."""
    keys = ("valve_switches", "solenoid_switches", "exhaust_events", "valve_switch_rate_hz")
    if run.valve_cmd is None:
        for k in keys:
            out[k], out[k + "_per_wheel"] = None, dict.fromkeys(WHEELS)
            notes[k] = "no valve commands recorded (/io/valve_cmd)"
        return
    cmd = np.rint(np.asarray(run.valve_cmd, dtype=float)).astype(int)
    switched = _changes(cmd)
    hold, exhaust = solenoid_currents(cmd)
    entered = _changes(exhaust) & exhaust
    entered[0] = exhaust[0]
    _wheel_sums(switched, "valve_switches", out)
    coils = _changes(hold).astype(int) + _changes(exhaust).astype(int)
    out["solenoid_switches"] = int(coils.sum())
    out["solenoid_switches_per_wheel"] = {w: int(coils[:, j].sum()) for j, w in enumerate(WHEELS)}
    _wheel_sums(entered, "exhaust_events", out)
    if active is None:
        out["valve_switch_rate_hz"] = None
        out["valve_switch_rate_hz_per_wheel"] = dict.fromkeys(WHEELS)
        notes["valve_switch_rate_hz"] = "no truth ABS activity (see abs_active_s)"
    else:
        _rates(switched, active, b.t, "valve_switch_rate_hz", out)


def pressure_releases(
    pressure_pa: np.ndarray, depth_pa: float, tolerance_pa: float = 1.0
) -> np.ndarray:
    """(N,) bool: one sample per release of one wheel's chamber pressure, a run of samples over
    which the pressure never rises (by more than ``tolerance_pa``) and falls by more than
    ``depth_pa`` in all; marked where its fall first exceeds ``depth_pa``."""
    x = np.asarray(pressure_pa, dtype=float)
    marks = np.zeros(x.size, dtype=bool)
    i = 0
    while i < x.size - 1:
        j, low, marked = i, x[i], False
        while j + 1 < x.size and x[j + 1] <= low + tolerance_pa:
            j += 1
            low = min(low, x[j])
            if not marked and x[i] - low > depth_pa:
                marks[j] = marked = True
        i = max(j, i + 1)
    return marks


def _abs_cycle(
    run: RunSeries,
    b: _Basis,
    p: MetricParams,
    active: np.ndarray | None,
    out: dict[str, Any],
    notes: dict[str, str],
) -> None:
    """abs_cycle_hz (and _per_wheel), abs_releases_per_wheel (module docstring)."""
    out["abs_cycle_hz"], out["abs_cycle_hz_per_wheel"] = None, dict.fromkeys(WHEELS)
    out["abs_releases_per_wheel"] = dict.fromkeys(WHEELS)
    out["abs_cycle_release_pa"] = p.abs_cycle_release_pa  # the depth, in every run's metrics
    if run.chamber_pressure_pa is None or active is None:
        notes["abs_cycle_hz"] = "chamber pressures or truth ABS activity not recorded"
        return
    pc = np.asarray(run.chamber_pressure_pa, dtype=float)
    starts = np.stack(
        [
            pressure_releases(pc[:, j], p.abs_cycle_release_pa, p.rise_tolerance_pa)
            for j in range(4)
        ],
        axis=1,
    )
    out["abs_releases_per_wheel"] = {
        w: int((starts[:, j] & active[:, j]).sum()) for j, w in enumerate(WHEELS)
    }
    _rates(starts, active, b.t, "abs_cycle_hz", out)


def compute_metrics(run: RunSeries, params: MetricParams | None = None) -> dict[str, Any]:
    """The metrics dict of one run (module docstring for the definitions)."""
    p = params or MetricParams()
    b = _Basis.of(run)
    notes: dict[str, str] = {}
    out: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    out["strategy"] = run.strategy
    out["scenario"] = run.scenario
    out["brake_onset_s"] = b.t_b
    out["v0_mps"] = b.v0
    active = abs_activity(run, p)
    plant = _RunPlant.of(run)
    _stopping(b, p, out, notes)
    _mfdd(b, p, out, notes)
    _adhesion(run, b, p, plant, out, notes)
    _energy(run, p, plant, active, out, notes)
    _abs_active(run, b, active, out, notes)
    _slip(run, b, p, active, out, notes)
    _wheel_lock(run, b, p, out)
    _stability(run, b, out)
    _air(run, out, notes)
    _compressor(run, plant, out, notes)
    _valve_duty(run, b, active, out, notes)
    _abs_cycle(run, b, p, active, out, notes)
    out["duration_s"] = float(b.t[-1] - b.t[0])
    out["notes"] = notes
    return out


def write_metrics_json(metrics: Mapping[str, Any], path: str | os.PathLike) -> None:
    """Metrics as strict JSON (no NaN: missing values are null, see ``notes``)."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(metrics, fh, indent=2, sort_keys=False, allow_nan=False)
        fh.write("\n")


def metrics_from_mcap(
    path: str | os.PathLike, params: MetricParams | None = None
) -> dict[str, Any]:
    """`compute_metrics` of a recording (plus ``source``: the file)."""
    run = series_from_mcap(path)
    out = compute_metrics(run, params)
    out["source"] = str(path)
    return out
