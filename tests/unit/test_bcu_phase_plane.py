"""The phase-plane law on the quarter-vehicle design model with a known road (docs/CONTROL.md).

The law is evaluated continuously (at the integration step) with F_x estimated the way the BCU
does it on the quarter vehicle, from the measured deceleration and the known load: F_x = m_t a.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebus_bcu.design_model import mu_burckhardt, peak_slip, quarter_derivatives
from ebus_bcu.laws.phase_plane import (
    dyna_torque_nm,
    effective_rate_1_s,
    phase_plane_torque,
    steady_torque_nm,
)

M_T = 4500.0  # kg, a quarter of a laden bus (test value)
J = 12.0  # kg m^2
R = 0.48  # m
G = 9.80665
K = 20.0  # 1/s
LAMBDA_STAR = 0.12
DT = 1e-4


def run_quarter(surface: str, slip0: float, v0: float = 20.0, t_end: float = 0.4):
    """Closed loop quarter vehicle + continuous phase-plane law; returns arrays t, slip, v, T_st."""
    v, omega = v0, v0 * (1.0 - slip0) / R
    ts, slips, vs, tst, tdy = [], [], [], [], []
    t = 0.0
    while t < t_end:
        s = 1.0 - omega * R / v
        # measured deceleration: the accelerometer sees dv/dt = -F_x / m_t (the BCU's estimate)
        dv, _, _ = quarter_derivatives(v, omega, 0.0, surface, M_T, J, R, G)
        decel = -dv
        fx_est = M_T * decel
        tp = phase_plane_torque(fx_est, decel, s, v, LAMBDA_STAR, K, R, J)
        ts.append(t)
        slips.append(s)
        vs.append(v)
        tst.append(tp.steady_nm)
        tdy.append(tp.dyna_nm)
        dv, domega, _ = quarter_derivatives(v, omega, tp.total_nm, surface, M_T, J, R, G)
        v += dv * DT
        omega += domega * DT
        t += DT
    return np.array(ts), np.array(slips), np.array(vs), np.array(tst), np.array(tdy)


def fitted_rate(t: np.ndarray, slip: np.ndarray) -> float:
    """Exponential rate of |lambda - lambda*| over the part of the transient well above noise."""
    err = np.abs(slip - LAMBDA_STAR)
    e0 = err[0]
    sel = (err < 0.9 * e0) & (err > 0.02 * e0)
    slope = np.polyfit(t[sel], np.log(err[sel]), 1)[0]
    return -slope


@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "snow"])
@pytest.mark.parametrize("slip0", [0.02, 0.4], ids=["from_below", "from_above"])
def test_slip_converges_to_lambda_star_at_rate_k(surface: str, slip0: float) -> None:
    t, slip, _, _, tdy = run_quarter(surface, slip0)
    rate = fitted_rate(t, slip)
    np.testing.assert_allclose(rate, K, rtol=0.10)
    assert abs(slip[-1] - LAMBDA_STAR) < 1e-3
    # monotonic approach, no overshoot beyond 1 % of the initial error
    err = slip - LAMBDA_STAR
    assert np.all(np.sign(err[err != 0]) == np.sign(err[0])) or np.max(
        np.abs(err[np.sign(err) != np.sign(err[0])])
    ) < 0.01 * abs(err[0])
    # T_dyna releases (negative) above lambda*, adds (positive) below
    assert np.sign(tdy[0]) == -np.sign(slip0 - LAMBDA_STAR)


@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "snow"])
def test_t_steady_is_the_equilibrium_torque(surface: str) -> None:
    _, _, _, tst, tdy = run_quarter(surface, 0.3)
    # closed-form equilibrium of the design model at lambda*: dlambda/dt = 0
    fx_eq = mu_burckhardt(LAMBDA_STAR, surface) * M_T * G
    t_eq = fx_eq * (R + J * (1.0 - LAMBDA_STAR) / (R * M_T))
    np.testing.assert_allclose(tst[-1], t_eq, rtol=2e-3)
    assert abs(tdy[-1]) < 0.01 * t_eq
    # and holding exactly T_eq at lambda* keeps the slip still (derivative ~ 0)
    v = 15.0
    omega = v * (1 - LAMBDA_STAR) / R
    dv, domega, _ = quarter_derivatives(v, omega, t_eq, surface, M_T, J, R, G)
    dlambda = (-domega * R / v) + omega * R * dv / v**2
    assert abs(dlambda) < 1e-9


def test_steady_and_dyna_closed_forms() -> None:
    fx, decel, s, v = 30000.0, 6.0, 0.1, 12.0
    np.testing.assert_allclose(
        steady_torque_nm(fx, decel, s, R, J), fx * R + J * (1 - s) * decel / R, rtol=1e-12
    )
    np.testing.assert_allclose(
        dyna_torque_nm(0.2, LAMBDA_STAR, v, R, J, K), -(J * v * K / R) * 0.08, rtol=1e-12
    )
    assert dyna_torque_nm(LAMBDA_STAR, LAMBDA_STAR, v, R, J, K) == 0.0
    # standstill: T_dyna vanishes with v (no division by v anywhere in the law)
    assert dyna_torque_nm(0.5, LAMBDA_STAR, 0.0, R, J, K) == 0.0


@pytest.mark.parametrize("k", [5.0, 20.0, 60.0])
def test_discrete_gain_gives_exp_minus_k_dt_per_cycle(k: float) -> None:
    """Sampled at dt with the torque held, the linearised slip error obeys
    e[n+1] = (1 - k_d dt) e[n]; the discrete gain makes that exp(-k dt) exactly."""
    dt = 0.01
    kd = effective_rate_1_s(k, dt, discrete=True)
    np.testing.assert_allclose(1.0 - kd * dt, math.exp(-k * dt), rtol=1e-12)
    assert effective_rate_1_s(k, dt, discrete=False) == k
    # the naive gain decays faster than asked: (1 - k dt) < exp(-k dt)
    assert 1.0 - k * dt < math.exp(-k * dt)


def test_lambda_star_is_near_the_peak_of_every_surface_used() -> None:
    """lambda* = 0.12 keeps >= 97 % of the peak friction on dry/wet asphalt and snow."""
    for surface in ("dry_asphalt", "wet_asphalt", "snow"):
        ratio = mu_burckhardt(LAMBDA_STAR, surface) / mu_burckhardt(peak_slip(surface), surface)
        assert ratio > 0.97, surface
