"""Impedance force control (eq. 33) and the approach law, on a 1-D plant.

Plant: tool depth x [m] along the tool axis (+ into the surface), ẋ follows v_f through the 6 ms
servo lag (1 ms substeps), contact force f = k max(0, x - x_s) with k = 4000 N/m, controller at
125 Hz. Bounds come from the linear design (force.py): first-order build-up with time constant
1 / (k k_fp) = 0.25 s, then the PI loop with ζ ≈ 0.8.
"""

from __future__ import annotations

from math import exp

import numpy as np
import pytest

from planners.controller.approach import approach_speed
from planners.controller.force import ImpedanceForceControl
from planners.controller.gains import ControllerGains

K_PAD = 4000.0  # [N/m]
DT = 0.008  # [s]
F_D = 10.0  # [N]


def make_loop(gains: ControllerGains = ControllerGains()) -> ImpedanceForceControl:  # noqa: B008
    return ImpedanceForceControl(gains.k_fp, gains.k_fd, F_D, gains.force_integral_limit_N_s,
                                 gains.force_integral_band_N)


def run_plant(loop, duration, x0=0.0, surface_velocity=0.0, lag=0.006):
    """Force at each control step; the surface moves toward the tool at ``surface_velocity``."""
    x, v, x_s = x0, 0.0, 0.0
    h = DT / 8
    alpha = 1.0 - exp(-h / lag)
    forces = []
    for _ in range(int(round(duration / DT))):
        f = K_PAD * max(0.0, x - x_s)
        forces.append(f)
        v_cmd = loop.update(f, f > 0.0, DT)
        for _ in range(8):
            v += alpha * (v_cmd - v)
            x += v * h
            x_s -= surface_velocity * h
    return np.array(forces)


def test_signs():
    loop = make_loop()
    assert loop.update(F_D + 5.0, True, DT) < 0.0  # pressing too hard: retract (-Z)
    loop.reset()
    assert loop.update(F_D - 5.0, True, DT) > 0.0  # too light: push in (+Z)
    loop.reset()
    assert loop.update(F_D, True, DT) == 0.0


def test_design_loop_gain_well_below_one():
    g = ControllerGains()
    assert g.k_fp * K_PAD * DT < 0.2  # discrete loop gain (gains.py): 0.13
    zeta = g.k_fp * K_PAD / (2.0 * np.sqrt(K_PAD * g.k_fd))
    assert 0.7 <= zeta <= 1.0


def test_converges_to_target_without_overshoot():
    forces = run_plant(make_loop(), 4.0)
    t = np.arange(len(forces)) * DT
    assert np.max(forces) < 1.05 * F_D  # band-limited integral: < 5 % overshoot (3.6 %)
    assert np.all(np.abs(forces[t > 2.5] - F_D) < 0.05)
    # build-up at the P time constant 1 / (k k_fp) = 62.5 ms: 63 % after ~63 ms (+ lags)
    i = int(np.argmax(forces >= 0.63 * F_D))
    assert 0.05 <= t[i] <= 0.12


def test_integral_removes_steady_error_under_constant_normal_velocity():
    """A surface approaching at 2 mm/s: P alone leaves f_e = v / k_fp; the integral removes it."""
    g = ControllerGains()
    forces = run_plant(make_loop(), 8.0, surface_velocity=0.002)
    assert abs(forces[-1] - F_D) < 0.05
    p_only = run_plant(make_loop(ControllerGains(k_fd=0.0)), 8.0, surface_velocity=0.002)
    assert p_only[-1] - F_D == pytest.approx(0.002 / g.k_fp, rel=0.02)


def test_integrator_frozen_out_of_contact_and_outside_band():
    loop = make_loop()
    for _ in range(100):
        loop.update(0.0, False, DT)
    assert loop.force_integral_N_s == 0.0
    loop.update(0.0, True, DT)  # in contact but |f_e| = 10 N > band
    assert loop.force_integral_N_s == 0.0
    loop.update(F_D + 1.0, True, DT)
    assert loop.force_integral_N_s == pytest.approx(1.0 * DT)
    with pytest.raises(ValueError, match="finite"):
        loop.update(float("nan"), True, DT)


def test_free_space_force_loop_hits_at_k_fp_f_d():
    """Out of contact eq. 33 moves at k_fp f_d: from 10 mm it lands at that speed (the naive
    baseline's approach)."""
    g = ControllerGains()
    loop = make_loop()
    assert loop.update(0.0, False, DT) == pytest.approx(g.k_fp * F_D)


def test_approach_law():
    g = ControllerGains()

    def v(d):
        return approach_speed(d, g.landing_speed_mps, g.approach_gain, g.approach_margin_m,
                              g.approach_speed_max_mps)

    assert v(0.0) == g.landing_speed_mps
    assert v(-0.01) == g.landing_speed_mps  # below the planned surface: keep creeping
    assert v(g.approach_margin_m) == g.landing_speed_mps
    assert v(0.005) == pytest.approx(
        g.landing_speed_mps + g.approach_gain * (0.005 - g.approach_margin_m))
    assert v(1.0) == g.approach_speed_max_mps
    assert v(0.0) * 3 < g.k_fp * F_D  # 3x gentler than the force loop alone
