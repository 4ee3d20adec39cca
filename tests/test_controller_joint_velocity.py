"""Joint-velocity synthesis (eqs. 32/34) and the damped least-squares inverse.

Far from singularities λ = 0 and q̇ solves J q̇ = V to rounding (1e-12 relative to |q̇|, J's
condition number there is ~6). At the UR wrist singularity (q_5 = 0, σ_min ~ 1e-17) λ = λ_max
and |q̇| <= |V| / (2 λ_max) (the largest gain σ / (σ² + λ²) is 1 / (2 λ)).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from controller_harness import robot, start_configuration, weave_path

from planners.controller.gains import ControllerGains
from planners.controller.joint_velocity import (
    damped_inverse_solve,
    damping_for,
    heading_last_joint_velocity_command,
    joint_velocity_command,
    scale_to_limits,
    tool_twist,
    travel_twist,
)

G = ControllerGains()


def local_jacobian(q):
    rob = robot()
    data = rob.model.createData()
    pin.framesForwardKinematics(rob.model, data, q)
    return pin.computeFrameJacobian(rob.model, data, q, rob.tcp_frame_id, pin.LOCAL)


def test_twist_layout():
    twist = tool_twist(np.array([0.1, 0.2, 0.3]), 0.05, -0.002)
    np.testing.assert_array_equal(twist, [0.0, 0.05, -0.002, 0.1, 0.2, 0.3])
    # along tool Y, the travel twist is eq. 34's; otherwise v_d along û plus v_f along z
    np.testing.assert_array_equal(
        travel_twist(np.array([0.1, 0.2, 0.3]), np.array([0.0, 2.0, 0.0]), 0.05, -0.002), twist)
    u = np.array([0.6, 0.0, 0.8])
    np.testing.assert_allclose(travel_twist(np.zeros(3), 3.0 * u, 0.05, -0.002),
                               [0.03, 0.0, 0.04 - 0.002, 0.0, 0.0, 0.0], atol=1e-17)


def test_exact_inverse_far_from_singularity():
    q = start_configuration(weave_path(), s=2.0)
    J = local_jacobian(q)
    rng = np.random.default_rng(3)
    for _ in range(5):
        twist = rng.normal(size=6) * np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5])
        qd, sigma_min, lam = damped_inverse_solve(J, twist, G.sigma_threshold, G.damping_max)
        assert sigma_min > 0.2 and lam == 0.0
        exact = np.linalg.solve(J, twist)
        np.testing.assert_allclose(qd, exact, rtol=0, atol=1e-12 * np.linalg.norm(exact))
        np.testing.assert_allclose(J @ qd, twist, atol=1e-13)


def test_bounded_at_wrist_singularity():
    q = np.array([0.0, -1.2, 1.5, -1.9, 0.0, 0.0])  # q_5 = 0: wrist singularity
    J = local_jacobian(q)
    twist = np.array([0.0, 0.05, 0.0, 0.3, 0.3, 0.3])
    qd, sigma_min, lam = damped_inverse_solve(J, twist, G.sigma_threshold, G.damping_max)
    assert sigma_min < 1e-12
    assert lam == pytest.approx(G.damping_max)
    assert np.all(np.isfinite(qd))
    assert np.linalg.norm(qd) <= np.linalg.norm(twist) / (2 * G.damping_max) * (1 + 1e-12)
    dls = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), twist)
    np.testing.assert_allclose(qd, dls, atol=1e-10)
    # near (not at) the singularity the damping fades in continuously
    near = damped_inverse_solve(local_jacobian(q + np.array([0, 0, 0, 0, 0.02, 0])), twist,
                                G.sigma_threshold, G.damping_max)
    assert 0.0 < near[2] < G.damping_max


def test_damping_schedule():
    assert damping_for(0.2, 0.05, 0.05) == 0.0
    assert damping_for(0.05, 0.05, 0.05) == 0.0
    assert damping_for(0.0, 0.05, 0.05) == 0.05
    assert damping_for(0.049999, 0.05, 0.05) < 1e-3  # continuous at the threshold


def test_limit_scaling_keeps_direction():
    limits = np.array([2.0, 2.0, 3.0, 3.0, 3.0, 3.0])
    qd = np.array([4.0, -1.0, 0.5, 0.0, 6.0, 1.0])
    scaled, factor = scale_to_limits(qd, limits)
    assert factor == pytest.approx(0.5)
    np.testing.assert_allclose(scaled, 0.5 * qd)
    assert np.all(np.abs(scaled) <= limits + 1e-15)
    same, one = scale_to_limits(0.1 * qd, limits)
    assert one == 1.0
    np.testing.assert_array_equal(same, 0.1 * qd)
    sol = joint_velocity_command(np.eye(6), qd, limits, 0.05, 0.05)
    assert sol.velocity_scale == pytest.approx(0.5)


def test_heading_gives_way_first_to_the_joint_limits():
    """The rate about the tool axis is scaled first; the rest of the twist (travel, force, tilt)
    is kept exactly while it fits the limits, and scaled as before when it alone does not."""
    q = start_configuration(weave_path(), s=2.0)
    J = local_jacobian(q)
    limits = robot().velocity_limits
    small = np.array([0.0, 0.05, 0.001, 0.1, 0.2, 0.5])
    exact = joint_velocity_command(J, small, limits, G.sigma_threshold, G.damping_max)
    same = heading_last_joint_velocity_command(J, small, limits, G.sigma_threshold,
                                               G.damping_max)
    np.testing.assert_allclose(same.joint_velocity, exact.joint_velocity, atol=1e-14)
    assert same.velocity_scale == same.heading_scale == 1.0
    fast = small.copy()
    fast[5] = 8.0  # about the tool axis, beyond the wrist's 3.2 rad/s
    sol = heading_last_joint_velocity_command(J, fast, limits, G.sigma_threshold, G.damping_max)
    assert sol.velocity_scale == 1.0 and 0.0 < sol.heading_scale < 1.0
    assert np.all(np.abs(sol.joint_velocity) <= limits * (1 + 1e-12))
    assert np.max(np.abs(sol.joint_velocity) / limits) == pytest.approx(1.0, rel=1e-12)
    twist = J @ sol.joint_velocity
    np.testing.assert_allclose(twist[:5], fast[:5], atol=1e-12)  # all but the heading rate
    assert twist[5] == pytest.approx(sol.heading_scale * fast[5], rel=1e-12)
    whole = joint_velocity_command(J, fast, limits, G.sigma_threshold, G.damping_max)
    assert whole.velocity_scale < 0.5  # the old way: the travel slowed with the heading
    too_fast = fast * np.array([1.0, 60.0, 1.0, 1.0, 1.0, 1.0])  # travel alone over a limit
    sol = heading_last_joint_velocity_command(J, too_fast, limits, G.sigma_threshold,
                                              G.damping_max)
    assert sol.heading_scale == 0.0 and sol.velocity_scale < 1.0
    assert np.all(np.abs(sol.joint_velocity) <= limits * (1 + 1e-12))
