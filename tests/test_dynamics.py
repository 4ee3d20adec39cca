"""CasADi RNEA / ABA / TCP kinematics against Pinocchio at random states (tolerance 1e-9).

The CasADi expressions restate the same algorithms in double precision, so they agree with
Pinocchio to rounding (~1e-12 for torques of ~100 N m); 1e-9 leaves margin for accumulation.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planners.robot import load_robot
from planners.trajectory.dynamics import build_dynamics, joint_axes


@pytest.fixture(scope="module", params=["ur10", "ur5"])
def setup(request):
    robot = load_robot(request.param)
    return robot, build_dynamics(robot.model, robot.tcp_frame_id)


def _states(robot, n=5, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        yield q, rng.uniform(-2.0, 2.0, robot.nq), rng.uniform(-5.0, 5.0, robot.nq)


def test_rnea_matches_pinocchio(setup):
    robot, dyn = setup
    data = robot.new_data()
    for q, qd, qdd in _states(robot):
        expected = pin.rnea(robot.model, data, q, qd, qdd)
        np.testing.assert_allclose(np.asarray(dyn.rnea(q, qd, qdd)).ravel(), expected,
                                   rtol=0, atol=1e-9)


def test_aba_matches_pinocchio(setup):
    robot, dyn = setup
    data = robot.new_data()
    for q, qd, tau in _states(robot, seed=1):
        tau = 20.0 * tau
        expected = pin.aba(robot.model, data, q, qd, tau)
        np.testing.assert_allclose(np.asarray(dyn.aba(q, qd, tau)).ravel(), expected,
                                   rtol=0, atol=1e-9)


def test_tcp_kinematics_match_pinocchio(setup):
    robot, dyn = setup
    data = robot.new_data()
    for q, qd, _ in _states(robot, seed=2):
        pose = robot.tcp_pose(q, data)
        p, rot, v = (np.asarray(x) for x in dyn.tcp(q, qd))
        pin.computeJointJacobians(robot.model, data, q)
        jac = pin.getFrameJacobian(robot.model, data, robot.tcp_frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(p.ravel(), pose.translation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rot, pose.rotation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.asarray(dyn.tcp_jacobian(q)), jac[:3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(v.ravel(), jac[:3] @ qd, rtol=0, atol=1e-9)


def test_tcp_acceleration_matches_pinocchio(setup):
    """d(J_v q̇)/dt against Pinocchio's classical frame acceleration (world-aligned), and the
    finite difference of the TCP velocity along q(t) = q + q̇ t + q̈ t²/2 (central, h = 1e-5 s:
    error O(h²) ≈ 1e-9 m/s² on these magnitudes)."""
    robot, dyn = setup
    data = robot.new_data()
    for q, qd, qdd in _states(robot, seed=3):
        pin.forwardKinematics(robot.model, data, q, qd, qdd)
        expected = pin.getFrameClassicalAcceleration(
            robot.model, data, robot.tcp_frame_id, pin.LOCAL_WORLD_ALIGNED).linear
        a = np.asarray(dyn.tcp_acceleration(q, qd, qdd)).ravel()
        np.testing.assert_allclose(a, expected, rtol=0, atol=1e-9)
        h = 1e-5
        v_plus, v_minus = (np.asarray(dyn.tcp(q + qd * t + 0.5 * qdd * t**2, qd + qdd * t)[2])
                           .ravel() for t in (h, -h))
        np.testing.assert_allclose(a, (v_plus - v_minus) / (2 * h), rtol=0, atol=1e-6)


def test_joint_axes_read_from_model():
    robot = load_robot("ur10")
    np.testing.assert_array_equal(joint_axes(robot.model)[0], [0.0, 0.0, 1.0])  # RZ pan
    np.testing.assert_array_equal(joint_axes(robot.model)[1], [0.0, 1.0, 0.0])  # RY lift


def test_unaligned_revolute_axis_and_unsupported_joint():
    model = pin.Model()
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    jid = model.addJoint(0, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Identity(), "j0")
    model.appendBodyToJoint(jid, pin.Inertia.FromBox(2.0, 0.1, 0.2, 0.3),
                            pin.SE3(np.eye(3), np.array([0.1, 0.2, 0.3])))
    fid = model.addFrame(pin.Frame("tip", jid, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5])),
                                   pin.FrameType.OP_FRAME))
    np.testing.assert_allclose(joint_axes(model)[0], axis, atol=1e-15)
    dyn = build_dynamics(model, fid)
    data = model.createData()
    q, qd, qdd = np.array([0.7]), np.array([-1.3]), np.array([2.1])
    np.testing.assert_allclose(np.asarray(dyn.rnea(q, qd, qdd)).ravel(),
                               pin.rnea(model, data, q, qd, qdd), atol=1e-9)
    prismatic = pin.Model()
    prismatic.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    with pytest.raises(ValueError, match="JointModelPX"):
        joint_axes(prismatic)
