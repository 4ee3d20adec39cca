"""Impedance force control (eq. 33) and the landing law, on a 1-D plant.

Plant: tool depth x [m] along the tool axis (+ into the surface), ẋ follows v_f through the 6 ms
servo lag (1 ms substeps), contact force f = k max(0, x - x_s) with the default pad's k
(4000 N/m), controller at the env's 125 Hz. The numbers the docstrings of force.py and
landing.py state are derived here from ``ControllerGains()`` and checked to appear there; the
simulated loop is then checked against them, with tolerances from what the linear design leaves
out: the servo lag (6 ms), the controller's sample-and-hold (one 8 ms step) and the sampling of
the force (one step).
"""

from __future__ import annotations

from math import atan, degrees, exp, sqrt

import numpy as np
import pytest
from scipy import signal

from planners.controller import force, landing
from planners.controller.force import ImpedanceForceControl
from planners.controller.gains import ControllerGains
from planners.controller.landing import landing_normal_speed, landing_time_s
from planners.robot import ToolSpec
from surface_finish_env.config import SetupConfig

K_PAD = ToolSpec().pad_stiffness_N_per_m  # [N/m], the default pad
DT = 1.0 / SetupConfig().control_rate_hz  # [s], the env's control period
F_D = SetupConfig().force_target_N  # [N]
LAG = 0.006  # [s], servo lag of the plant


def make_loop(gains: ControllerGains = ControllerGains()) -> ImpedanceForceControl:  # noqa: B008
    return ImpedanceForceControl(gains.k_fp, gains.k_fd, F_D, gains.force_integral_limit_N_s,
                                 gains.force_integral_band_N)


def run_plant(loop, duration, x0=0.0, surface_velocity=0.0, lag=LAG):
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


def design(g: ControllerGains = ControllerGains()) -> dict[str, float]:  # noqa: B008
    """The linear design of force.py's docstring, from the gains and the default pad."""
    kp, kd = K_PAD * g.k_fp, K_PAD * g.k_fd
    w_n = sqrt(kd)
    # crossover of the open loop k (k_fp s + k_fd) / s²: ω⁴ = kp² ω² + kd²
    w_c = sqrt((kp * kp + sqrt(kp**4 + 4.0 * kd * kd)) / 2.0)
    _, y = signal.step(signal.lti([kp, kd], [1.0, kp, kd]), T=np.linspace(0.0, 3.0, 30001))
    return {"tau_s": 1.0 / kp, "loop_gain": kp * DT, "w_n": w_n, "zeta": kp / (2.0 * w_n),
            "zero": g.k_fd / g.k_fp, "w_c": w_c, "phase_margin_deg": degrees(atan(kp * w_c / kd)),
            "overshoot_unbanded": float(y.max()) - 1.0}


def test_force_docstring_numbers_are_the_defaults():
    """Each number force.py states, recomputed from ControllerGains() and the default pad."""
    d = design()
    g = ControllerGains()
    for text in (f"= {d['tau_s'] * 1e3:.1f} ms", f"= {d['loop_gain']:.3f}",
                 f"= {d['w_n']:.1f} rad/s", f"= {d['zeta']:.2f}", f"= {d['zero']:.0f} 1/s",
                 f"k_fp = {g.k_fp:.0e} (m/s)/N", f"k_fd = {g.k_fd:.0e} (m/s)/(N s)",
                 f"crosses over at {d['w_c']:.1f} rad/s with {d['phase_margin_deg']:.0f}°",
                 f"overshoots ({d['overshoot_unbanded'] * 100:.0f} %",
                 f"v / k_fp ({0.002 / g.k_fp:.1f} N for 2 mm/s)",
                 f"({g.force_integral_band_N:.0f} N by"):
        assert text.replace("e-0", "e-") in force.__doc__, text
    assert d["loop_gain"] < 1.0  # the sampled P loop's monotone limit
    # the ~18 ms of lag, hold and delay cost less phase than the margin
    assert degrees(d["w_c"] * (LAG + DT / 2 + DT)) == pytest.approx(17.0, abs=0.5)


def test_converges_to_target_without_overshoot():
    forces = run_plant(make_loop(), 4.0)
    t = np.arange(len(forces)) * DT
    assert np.max(forces) < 1.05 * F_D  # band-limited integral: < 5 % overshoot (force.py)
    assert np.all(np.abs(forces[t > 2.5] - F_D) < 0.05)


def test_build_up_at_the_p_time_constant():
    """The band keeps the integral off below f_d - 2 N > 0.63 f_d, so the build-up is the P
    loop's: 63 % after τ = 1 / (k k_fp), late by up to the lag, one hold and one sample."""
    forces = run_plant(make_loop(), 1.0)
    t = np.arange(len(forces)) * DT
    i = int(np.argmax(forces >= 0.63 * F_D))
    assert abs(t[i] - design()["tau_s"]) <= LAG + 2 * DT


def test_unbanded_integral_overshoots_as_the_linear_model():
    """Why the band exists: integrating during the build-up overshoots as the continuous PI
    model predicts (16 %); the lag and hold add a little (bound: 2 points)."""
    forces = run_plant(make_loop(ControllerGains(force_integral_band_N=1e9)), 4.0)
    overshoot = np.max(forces) / F_D - 1.0
    assert overshoot == pytest.approx(design()["overshoot_unbanded"], abs=0.02)
    assert overshoot > 0.05  # the banded loop's bound would not hold without the band


def test_integral_removes_steady_error_under_constant_normal_velocity():
    """A surface approaching at 2 mm/s: P alone leaves f_e = v / k_fp; the integral removes it.
    (rel 2 %: the lag adds v τ k of force, 0.05 N.)"""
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
    controller's landing)."""
    g = ControllerGains()
    loop = make_loop()
    assert loop.update(0.0, False, DT) == pytest.approx(g.k_fp * F_D)


def test_landing_law():
    g = ControllerGains()

    def v(d):
        return landing_normal_speed(d, g.landing_speed_mps, g.landing_gain, g.landing_margin_m,
                              g.landing_speed_max_mps)

    assert v(0.0) == g.landing_speed_mps
    assert v(-0.01) == g.landing_speed_mps  # below the planned surface: keep creeping
    assert v(g.landing_margin_m) == g.landing_speed_mps
    assert v(0.005) == pytest.approx(
        g.landing_speed_mps + g.landing_gain * (0.005 - g.landing_margin_m))
    assert v(1.0) == g.landing_speed_max_mps
    assert v(0.0) * 3 < g.k_fp * F_D  # 3x gentler than the force loop alone


def run_landing(gains, height_m, landing_law=True):
    """From ``height_m`` above the part (planned = real surface): the landing law out of
    contact (or eq. 33 alone), eq. 33 in contact. (contact time [s], tool speed then [m/s])."""
    loop = make_loop(gains)
    x, v = -height_m, 0.0
    h = DT / 8
    alpha = 1.0 - exp(-h / LAG)
    t = 0.0
    for _ in range(int(round(5.0 / DT))):
        f = K_PAD * max(0.0, x)
        if landing_law and f <= 0.0:
            v_cmd = landing_normal_speed(-x, gains.landing_speed_mps, gains.landing_gain,
                                   gains.landing_margin_m, gains.landing_speed_max_mps)
        else:
            v_cmd = loop.update(f, f > 0.0, DT)
        for _ in range(8):
            v += alpha * (v_cmd - v)
            x += v * h
            t += h
            if x >= 0.0:
                return t, v
    raise AssertionError("no contact within 5 s")


def test_landing_speed_and_time_are_the_docstrings():
    """landing.py: from 10 mm the tool lands at v_land after landing_time_s (1.2 s); eq. 33
    alone hits at k_fp f_d (40 mm/s) after 0.25 s. The landing speed is exact to the lag's
    residual (v_land is held for d_m / v_land = 0.33 s >> 6 ms). The times are exact laws in
    continuous time; the lag delays the tool (<= 6 ms) and the sample-and-hold of a falling
    command speeds it (<= one step): |error| <= lag + one step."""
    g = ControllerGains()
    height = 0.010
    expected_t = landing_time_s(height, g.landing_speed_mps, g.landing_gain,
                                g.landing_margin_m, g.landing_speed_max_mps)
    t, v = run_landing(g, height)
    assert v == pytest.approx(g.landing_speed_mps, rel=1e-6)
    assert abs(t - expected_t) <= LAG + DT
    v_free = g.k_fp * F_D
    t_free, v_hit = run_landing(g, height, landing_law=False)
    assert v_hit == pytest.approx(v_free, rel=1e-3)  # the lag settles within 0.25 s / 6 ms
    assert abs(t_free - height / v_free) <= LAG + DT
    for text in (f"v_land = {g.landing_speed_mps * 1e3:.0f} mm/s",
                 f"v_max = {g.landing_speed_max_mps * 1e3:.0f} mm/s",
                 f"k_a = {g.landing_gain:.1f} 1/s", f"d_m = {g.landing_margin_m * 1e3:.0f} mm",
                 f"at {g.landing_speed_mps * 1e3:.0f} mm/s about {expected_t:.1f} s",
                 f"hit at {v_free * 1e3:.0f} mm/s, after 10 mm / ({v_free * 1e3:.0f} mm/s) = "
                 f"{height / v_free:.2f} s",
                 f"k_fp f_d ({v_free * 1e3:.0f} mm/s"):
        assert text in landing.__doc__, text


def test_tracking_gains_take_over_bumplessly_after_the_contact_settles():
    """The contact-phase schedule (``tracking_gain_scale``): landing gains until the force
    has stayed within the band for ``settle_s`` in contact, then a blend to the scaled gains
    over ``handover_s`` in which v_f moves only by what the P gain's rise does to f_e (the
    integral's share k_fd f_i is continuous), and back to the landing gains on contact loss."""
    g = ControllerGains()
    scale, settle, handover = 4.0, 0.2, 0.1
    loop = ImpedanceForceControl(g.k_fp, g.k_fd, F_D, g.force_integral_limit_N_s,
                                 g.force_integral_band_N, scale, settle, handover)
    f = F_D + 0.5  # inside the band
    steps_to_settle = int(round(settle / DT))
    for _ in range(steps_to_settle - 1):
        loop.update(f, True, DT)
    assert loop.gain_factor == 1.0  # still landing gains
    integral_share = []
    for _ in range(int(round(handover / DT)) + 3):
        loop.update(f, True, DT)
        integral_share.append(loop.k_fd * loop.force_integral_N_s)
    assert loop.gain_factor == pytest.approx(scale)
    # bumpless: per step the integral's share moves by k_fd f_e dt only (no jump from the
    # rescaling), and the P share by the gain's rise on the same f_e
    steps = np.diff(integral_share)
    assert np.all(np.abs(steps) <= scale * g.k_fd * 0.5 * DT * (1 + 1e-9))
    loop.update(0.0, False, DT)  # lifted off
    assert loop.gain_factor == 1.0
    assert ImpedanceForceControl(g.k_fp, g.k_fd, F_D, 1.0).gain_factor == 1.0  # paper: one set


def test_the_paper_gains_are_the_defaults_without_the_schedule():
    assert ControllerGains.paper().tracking_gain_scale == 1.0
    with pytest.raises(ValueError, match="tracking_gain_scale"):
        ControllerGains(tracking_gain_scale=0.5)
