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


def make_scheduled_loop(g: ControllerGains = ControllerGains(),  # noqa: B008
                        k_ref: float | None = None) -> ImpedanceForceControl:
    return ImpedanceForceControl.from_gains(g, F_D, k_ref)


def test_tracking_gains_take_over_bumplessly_after_the_contact_settles():
    """The contact-phase schedule: landing gains until the force has stayed within the band
    for ``settle_s`` in contact, then a blend to the scaled gains over ``handover_s`` in which
    the integral's share k_fd f_i moves only by k_fd f_e dt per step (no jump from the
    rescaling), and back to the landing gains on contact loss."""
    g = ControllerGains()
    a, b = g.tracking_k_fp_scale, g.tracking_k_fd_scale
    assert a > 1.0 and b > 1.0  # the defaults schedule
    loop = make_scheduled_loop(g)
    f = F_D + 0.5  # inside the band
    for _ in range(int(round(g.tracking_settle_s / DT)) - 1):
        loop.update(f, True, DT)
    assert (loop.k_fp, loop.k_fd) == (g.k_fp, g.k_fd)  # still landing gains
    integral_share = []
    for _ in range(int(round(g.tracking_handover_s / DT)) + 3):
        loop.update(f, True, DT)
        integral_share.append(loop.k_fd * loop.force_integral_N_s)
    assert loop.k_fp == pytest.approx(a * g.k_fp) and loop.k_fd == pytest.approx(b * g.k_fd)
    steps = np.diff(integral_share)
    assert np.all(np.abs(steps) <= b * g.k_fd * 0.5 * DT * (1 + 1e-9))
    loop.update(0.0, False, DT)  # lifted off
    assert (loop.k_fp, loop.k_fd) == (g.k_fp, g.k_fd)


def test_the_paper_gains_are_one_set_and_the_scales_are_validated():
    paper = ControllerGains.paper()
    assert (paper.tracking_k_fp_scale, paper.tracking_k_fd_scale) == (1.0, 1.0)
    loop = make_scheduled_loop(paper)
    for _ in range(100):
        loop.update(F_D + 0.5, True, DT)
    assert (loop.k_fp, loop.k_fd) == (paper.k_fp, paper.k_fd)
    for name in ("tracking_k_fp_scale", "tracking_k_fd_scale"):
        with pytest.raises(ValueError, match=name):
            ControllerGains(**{name: 0.5})
    with pytest.raises(ValueError, match="tracking_scales"):
        ImpedanceForceControl(1e-3, 1e-2, F_D, 1.0, tracking_scales=(2.0, 0.9))


def test_tuned_gains_per_robot_come_from_the_one_table():
    from planners.controller.gains import TUNED_TRACKING_SCALES
    default = ControllerGains()
    assert (default.tracking_k_fp_scale, default.tracking_k_fd_scale) == \
        TUNED_TRACKING_SCALES["ur10"]
    for name, scales in TUNED_TRACKING_SCALES.items():
        g = ControllerGains.tuned(name)
        assert (g.tracking_k_fp_scale, g.tracking_k_fd_scale) == scales
        assert (g.k_fp, g.k_fd) == (default.k_fp, default.k_fd)  # the landing loop is shared
    with pytest.raises(ValueError, match="no tuned force loop"):
        ControllerGains.tuned("ur3")


def run_touch_down(loop, k_c, steps, x0=-2e-3, lag=LAG):
    """The 1-D plant of ``run_plant`` at stiffness ``k_c`` [N/m] with the tool's height above
    the surface d = -x passed on: start ``-x0`` above it, land on the P loop."""
    x, v = x0, 0.0
    h = DT / 8
    alpha = 1.0 - exp(-h / lag)
    for _ in range(steps):
        f = k_c * max(0.0, x)
        v_cmd = loop.update(f, f > 0.0, DT, -x) if f > 0.0 else 0.01
        for _ in range(8):
            v += alpha * (v_cmd - v)
            x += v * h
    return x


@pytest.mark.parametrize("k_c", [2000.0, 4000.0, 8000.0])
def test_the_touch_down_measures_the_stiffness_and_the_tracking_gains_keep_k_c_k_fp(k_c):
    """k_c ≈ f_c / (d_0 - d) at the hand-over. d_0 is the height at the first step in contact,
    up to one step of travel at the touch-down speed (10 mm/s × 8 ms = 0.08 mm) below the
    surface, against a compression of f_d / k_c (1.25-5 mm): the estimate is high by at most
    that ratio. The tracking scales are then multiplied by min(1, k_ref / k_c)."""
    g = ControllerGains()
    loop = make_scheduled_loop(g, K_PAD)
    run_touch_down(loop, k_c, int(round(1.0 / DT)))
    assert loop.tracking_share == 1.0
    compression = F_D / k_c
    assert loop.contact_stiffness_N_per_m == pytest.approx(
        k_c, rel=0.01 * DT / compression + 1e-3)
    factor = min(1.0, K_PAD / loop.contact_stiffness_N_per_m)
    assert loop.k_fp == pytest.approx(g.k_fp * max(1.0, g.tracking_k_fp_scale * factor))
    assert loop.k_fd == pytest.approx(g.k_fd * max(1.0, g.tracking_k_fd_scale * factor))
    if k_c >= K_PAD:  # the tracking loop gain k_c k_fp of the reference pad
        assert k_c * loop.k_fp == pytest.approx(K_PAD * g.k_fp * g.tracking_k_fp_scale,
                                                rel=0.01 * DT / compression + 1e-3)
    else:  # never stiffer than tuned
        assert loop.k_fp == pytest.approx(g.k_fp * g.tracking_k_fp_scale)


def test_a_contact_that_starts_pressed_keeps_the_landing_gains():
    """No compression seen from the first step in contact: no stiffness to scale by, so the
    cautious choice, the landing gains, tracks."""
    g = ControllerGains()
    loop = make_scheduled_loop(g, K_PAD)
    for _ in range(100):
        loop.update(F_D, True, DT, -2.5e-3)  # pressed at 10 N, not moving
    assert loop.tracking_share == 1.0
    assert (loop.k_fp, loop.k_fd) == (pytest.approx(g.k_fp), pytest.approx(g.k_fd))
    with pytest.raises(ValueError, match="normal_distance_m"):
        make_scheduled_loop(g, K_PAD).update(F_D, True, DT)  # d is needed for k_ref


def test_tracking_integrates_outside_the_band_and_caps_the_push_below_the_floor():
    """Once tracking, a force held out of the band by a disturbance is integrated (P alone
    leaves v / k_fp); a reading below the floor caps v_f toward the surface at the landing
    law's top speed, while the landing phase's build-up from 0 N is not capped."""
    g = ControllerGains()
    loop = make_scheduled_loop(g)
    for _ in range(100):
        loop.update(F_D, True, DT)
    f_out = F_D - 2.0 * g.force_integral_band_N
    before = loop.force_integral_N_s
    loop.update(f_out, True, DT)
    assert loop.force_integral_N_s - before == pytest.approx((f_out - F_D) * DT)
    floor = g.tracking_floor_fraction * F_D
    v_low = loop.update(0.9 * floor, True, DT)
    assert v_low == pytest.approx(g.landing_speed_max_mps)
    assert loop.k_fp * (F_D - 0.9 * floor) > g.landing_speed_max_mps  # the cap acted
    landing = make_scheduled_loop(g)
    assert landing.update(0.1, True, DT) == pytest.approx(g.k_fp * (F_D - 0.1))


def tracking_loop_after_hand_over() -> ImpedanceForceControl:
    loop = make_scheduled_loop()
    for _ in range(100):
        loop.update(F_D, True, DT)
    assert loop.tracking_share == 1.0 and loop.stiffness_factor == 1.0
    return loop


def test_ringing_above_the_crossover_halves_the_tracking_scales():
    """Each high-pass stage is H(z) = a (1 - 1/z) / (1 - a/z), a = 1 / (1 + 2π f_c T): a 10 Hz
    oscillation of 4 N leaves 4 |H|² in amplitude, whose mean square, averaged over two
    windows (1 - e^-2 of it), exceeds the threshold: the factor halves. The sensor's 0.2 N
    white noise leaves at most its variance (0.04 N²), and a 10 N ramp over 0.1 s (a pad's
    stiffness changing under the tool) a decaying transient of about
    (100 N/s × 20 ms)² τ / (2 window) = 0.2 N²: both below it."""
    from planners.controller.force import RINGING_HZ, RINGING_RMS_N, RINGING_WINDOW_S
    a = 1.0 / (1.0 + 2.0 * np.pi * RINGING_HZ * DT)
    z = np.exp(2j * np.pi * 10.0 * DT)
    gain = abs(a * (1.0 - 1.0 / z) / (1.0 - a / z)) ** 2
    assert (4.0 * gain) ** 2 / 2.0 * (1.0 - np.exp(-2.0)) > RINGING_RMS_N ** 2
    loop = tracking_loop_after_hand_over()
    t = np.arange(0.0, 2.0 * RINGING_WINDOW_S, DT)
    for ti in t:
        loop.update(F_D + 4.0 * np.sin(2.0 * np.pi * 10.0 * ti), True, DT)
    assert loop.stiffness_factor <= 0.5
    g = ControllerGains()
    assert loop.k_fp == pytest.approx(g.k_fp * max(1.0, g.tracking_k_fp_scale
                                                   * loop.stiffness_factor))
    quiet = tracking_loop_after_hand_over()
    rng = np.random.default_rng(0)
    for _ in range(int(round(5.0 / DT))):
        quiet.update(F_D + 0.2 * rng.standard_normal(), True, DT)
    ramp = np.concatenate([np.linspace(0.0, 10.0, int(round(0.1 / DT))),
                           np.full(int(round(1.0 / DT)), 10.0)])
    for df in ramp:
        quiet.update(F_D - 5.0 + df, True, DT)
    assert quiet.stiffness_factor == 1.0
    assert quiet.ringing_mean_square_N2 < RINGING_RMS_N ** 2
