"""Velocity-direction angles and the orientation law (eqs. 24-31).

The kinematic-model runs integrate eq. 24 under the law eq. 29 with RK4 at 5 ms: on the nominal
path the errors must stay at zero up to the RK4 truncation (observed ~1e-9 rad; bound 1e-6). The
paper's literal ds̄/dt = v_d feedforward is run through the same check to show it would fail it
by orders of magnitude. Finite differences: h = 1e-6, tolerance 1e-8 (rounding ~eps/h).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi, sqrt

import numpy as np
import pytest
from controller_harness import Surface, weave_path

from planners.controller.converging_path import converging_path_state
from planners.controller.gains import ControllerGains
from planners.controller.orientation import (
    DirectionAngles,
    OrientationFeedforward,
    OrientationPID,
    base_angular_velocity,
    direction_from_angles,
    orientation_feedforward,
    tool_angular_velocity,
    velocity_direction_angles,
    wrap_angle,
)
from planners.controller.path_evaluator import PathEvaluator

# The kinematic model below is eq. 24: the tool moves along its heading, so the path's
# convergence waits for the orientation loop, and the decay test needs the loop the paper's law
# was tuned with (critically damped at k_p / 2 = 20 rad/s, 1.7x β_s). The controller's defaults
# (k_p = 10) do not steer the travel through the heading (``travel_twist``); their closed loop is
# checked in test_controller_path_following.py and test_cornered_path.py.
GAINS = ControllerGains(k_p1=40.0, k_p2=40.0, k_i1=400.0, k_i2=400.0)
BETA = GAINS.beta_s  # [1/s]
K_P = GAINS.k_p1  # [1/s] (k_p2 equal)
K_I = GAINS.k_i1  # [1/s²]


@pytest.fixture(scope="module")
def path():
    return weave_path(Surface())


@pytest.mark.parametrize(("v", "theta", "psi"), [
    ((1.0, 1.0, 0.0), pi / 4, pi / 2),
    ((0.0, -2.0, 2.0), -pi / 2, pi / 4),
    ((-1.0, 0.0, -sqrt(3.0)), pi, 5 * pi / 6),
    ((0.3, 0.0, 0.0), 0.0, pi / 2),
    ((0.0, 0.0, 1.0), 0.0, 0.0),
])
def test_angles_of_hand_computed_vectors(v, theta, psi):
    angles = velocity_direction_angles(np.array(v))
    assert angles.theta == pytest.approx(theta, abs=1e-15)
    assert angles.psi == pytest.approx(psi, abs=1e-15)
    d = direction_from_angles(angles.theta, angles.psi)
    np.testing.assert_allclose(d, np.array(v) / np.linalg.norm(v), atol=1e-15)


def test_wrap_angle():
    assert wrap_angle(3 * pi / 2) == pytest.approx(-pi / 2)
    assert wrap_angle(-3 * pi / 2) == pytest.approx(pi / 2)
    assert wrap_angle(-pi) == pi
    assert wrap_angle(0.3) == 0.3


def test_base_angular_velocity_turns_direction_at_u():
    """Eq. 30: ω_b × d equals d/dt d(θ + u_1 t, ψ + u_2 t) (central difference)."""
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(20):
        theta, psi = rng.uniform(-pi, pi), rng.uniform(0.2, pi - 0.2)
        u_1, u_2 = rng.normal(size=2)
        fd = (direction_from_angles(theta + u_1 * h, psi + u_2 * h)
              - direction_from_angles(theta - u_1 * h, psi - u_2 * h)) / (2 * h)
        omega = base_angular_velocity(u_1, u_2, theta)
        np.testing.assert_allclose(np.cross(omega, direction_from_angles(theta, psi)), fd,
                                   atol=1e-8)


def test_tool_frame_angular_velocity():
    """Eq. 31: ω_ee is ω_b = ŵ w_θ expressed in the tool frame: same rate, rotated back by R."""
    omega = np.array([0.1, -0.2, 0.3])
    c, s = np.cos(0.4), np.sin(0.4)
    R_world_tool = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    omega_tool = tool_angular_velocity(R_world_tool, omega)
    np.testing.assert_allclose(R_world_tool @ omega_tool, omega, atol=1e-16)
    assert np.linalg.norm(omega_tool) == pytest.approx(np.linalg.norm(omega), rel=1e-15)
    # a rotation of 0.4 rad about world z: the tool sees ω's xy part turned by -0.4 rad
    np.testing.assert_allclose(omega_tool, [c * 0.1 + s * -0.2, -s * 0.1 + c * -0.2, 0.3],
                               atol=1e-16)


def test_feedforward_is_rate_along_converging_path(path):
    """ε_j = d/dt of θ_d, ψ_d while moving along Q at v_d (eqs. 27-28), with and without DC."""
    ev = PathEvaluator(path)
    h = 1e-6
    for s_c, offset in ((1.3, 0.0), (2.7, 0.004), (4.4, -0.006)):
        n = path.tool_axis(s_c)
        lateral = np.cross(path.unit_tangent(s_c), n)
        dc = offset * lateral + 0.001 * n
        state = converging_path_state(ev, path.position(s_c) + dc, s_c, 0.2, BETA)
        s_c, dc = state.scaled_arc_length, state.dc_world

        def angles_at(s, s_c=s_c, dc=dc):
            q_prime = path.tangent(s) + BETA * dc * np.exp(BETA * (s - s_c))
            return velocity_direction_angles(q_prime)

        rate = path.speed_mps / np.linalg.norm(state.tangent_world)  # ds̄/dt along Q
        a, b = angles_at(s_c + h), angles_at(s_c - h)
        ff = orientation_feedforward(state.tangent_world, state.curvature_world, path.speed_mps)
        assert ff.eps_1 == pytest.approx(rate * (a.theta - b.theta) / (2 * h), abs=1e-8)
        assert ff.eps_2 == pytest.approx(rate * (a.psi - b.psi) / (2 * h), abs=1e-8)


def test_orientation_pid_law():
    pid = OrientationPID((2.0, 3.0), (0.5, 0.25), (4.0, 5.0), integral_limit=10.0)
    ff = OrientationFeedforward(0.1, -0.2)
    desired = DirectionAngles(pi - 0.05, 1.5)
    first = pid.update(DirectionAngles(-pi + 0.05, 1.6), desired, ff, 0.01)
    assert first.e_1 == pytest.approx(0.1)  # wrapped across ±π
    assert first.e_2 == pytest.approx(0.1)
    assert first.u_1 == pytest.approx(0.1 - 2.0 * 0.1 - 4.0 * 0.001)  # no ė on the first call
    assert first.u_2 == pytest.approx(-0.2 - 3.0 * 0.1 - 5.0 * 0.001)
    second = pid.update(DirectionAngles(-pi + 0.07, 1.58), desired, ff, 0.01)
    assert second.u_1 == pytest.approx(0.1 - 2.0 * 0.12 - 0.5 * 2.0 - 4.0 * 0.0022)
    assert second.u_2 == pytest.approx(-0.2 - 3.0 * 0.08 + 0.25 * 2.0 - 5.0 * 0.0018)
    pid.reset()
    assert pid.integral_1 == pid.integral_2 == 0.0
    clamped = OrientationPID((0, 0), (0, 0), (1.0, 1.0), integral_limit=0.01)
    for _ in range(10):
        out = clamped.update(DirectionAngles(0.5, 0.5), DirectionAngles(0, 0), ff, 0.1)
    assert out.u_1 == pytest.approx(0.1 - 0.01)


@dataclass(frozen=True)
class KinematicRun:
    t: np.ndarray
    p_world: np.ndarray
    e: np.ndarray  # (N, 2)
    dc_norm: np.ndarray
    s: np.ndarray


def simulate_kinematic_model(path, p0, theta0, psi0, duration, feedforward_scale=1.0,
                             dt=0.005) -> KinematicRun:
    """RK4 on eq. 24 under eq. 29 (PI, continuous integrals), state (p, θ, ψ, ∫e_1, ∫e_2)."""
    ev = PathEvaluator(path)
    v_d = path.speed_mps
    hint = [path.project(p0).scaled_arc_length]

    def law(x):
        p = x[:3]
        state = converging_path_state(ev, p, hint[0], 0.5, BETA)
        desired = velocity_direction_angles(state.tangent_world)
        ff = orientation_feedforward(state.tangent_world, state.curvature_world, v_d)
        e_1 = wrap_angle(x[3] - desired.theta)
        e_2 = x[4] - desired.psi
        u_1 = feedforward_scale * ff.eps_1 - K_P * e_1 - K_I * x[5]
        u_2 = feedforward_scale * ff.eps_2 - K_P * e_2 - K_I * x[6]
        return state, e_1, e_2, u_1, u_2

    def f(x):
        _, e_1, e_2, u_1, u_2 = law(x)
        return np.concatenate((v_d * direction_from_angles(x[3], x[4]), [u_1, u_2, e_1, e_2]))

    x = np.concatenate((p0, [theta0, psi0, 0.0, 0.0]))
    rows = []
    for k in range(int(round(duration / dt))):
        state, e_1, e_2, _, _ = law(x)
        hint[0] = state.scaled_arc_length
        rows.append((k * dt, x[:3].copy(), (e_1, e_2), np.linalg.norm(state.dc_world),
                     state.scaled_arc_length))
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    t, p, e, dc, s = (np.array(c) for c in zip(*rows, strict=True))
    return KinematicRun(t, p, e, dc, s)


def test_nominal_path_errors_stay_zero(path):
    start = velocity_direction_angles(path.tangent(0.0))
    duration = path.duration_s - 0.2
    run = simulate_kinematic_model(path, path.position(0.0), start.theta, start.psi, duration)
    assert np.max(np.abs(run.e)) < 1e-6
    assert np.max(run.dc_norm) < 1e-7
    # s̄ is time-like: the reference advances at 1 s/s and the tool is at P̄(t)
    np.testing.assert_allclose(run.s, run.t, atol=1e-5)
    np.testing.assert_allclose(run.p_world, path.position(run.t), atol=1e-6)
    # The paper's literal ds̄/dt = v_d (ε scaled by v_d here) fails the same check by far.
    literal = simulate_kinematic_model(path, path.position(0.0), start.theta, start.psi,
                                       duration, feedforward_scale=path.speed_mps)
    assert np.max(np.abs(literal.e)) > 1e-3


def test_converging_from_offset_decays_at_beta(path):
    assert GAINS.k_p2 == K_P and GAINS.k_i2 == K_I
    s0 = 0.5
    n = path.tool_axis(s0)
    lateral = np.cross(path.unit_tangent(s0), n)
    start = velocity_direction_angles(path.tangent(s0))  # aligned with P̄, not yet with Q
    run = simulate_kinematic_model(path, path.position(s0) + 0.005 * lateral, start.theta,
                                   start.psi, duration=4.0)
    dc = run.dc_norm
    assert dc[0] == pytest.approx(0.005, rel=1e-3)
    horizon = 6.0 / -BETA  # six time constants: DC down to 0.25 %, still far above round-off
    assert np.all(np.diff(dc[run.t < horizon]) < 0.0)  # monotone
    assert dc[run.t <= horizon][-1] < 0.005 * np.exp(BETA * 0.8 * horizon)
    # rate over 1.5-5 time constants (after the orientation transient): β_s within 15 %
    window = (run.t >= 1.5 / -BETA) & (run.t <= 5.0 / -BETA)
    rate = np.polyfit(run.t[window], np.log(dc[window]), 1)[0]
    assert rate == pytest.approx(BETA, rel=0.15)
    assert abs(float(np.max(np.abs(run.e[run.t > 1.0])))) < 0.02
