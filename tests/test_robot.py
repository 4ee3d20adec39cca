"""Robot loading and the Pinocchio model against MuJoCo's, built from the same URDF."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from planners.parts import default_workpiece
from planners.robot import ToolSpec, load_robot
from surface_finish_env import mjcf


@pytest.fixture(scope="module", params=["ur10", "ur5"])
def robot_and_model(request):
    robot = load_robot(request.param)
    model = mjcf.build_model(robot, default_workpiece(request.param))
    return robot, model


def test_unknown_robot_lists_valid_names():
    with pytest.raises(ValueError, match=r"valid robots: \['ur10', 'ur5'\]"):
        load_robot("ur3e")


def test_bad_tool_parameter_is_named():
    with pytest.raises(ValueError, match="pad_stiffness_N_per_m"):
        ToolSpec(pad_stiffness_N_per_m=-1.0)


def test_limits_come_from_the_urdf():
    robot = load_robot("ur10")
    np.testing.assert_allclose(robot.effort_limits, [330, 330, 150, 54, 54, 54])
    np.testing.assert_allclose(robot.velocity_limits, [2.16, 2.16, 3.15, 3.2, 3.2, 3.2])
    assert robot.tool.tcp_offset_m[2] == pytest.approx(0.165)


def test_forward_kinematics_and_inertia_agree(robot_and_model):
    """TCP pose, joint-space inertia and gravity torques of both models at random
    configurations: the same URDF and tool parameters, so agreement is to round-off."""
    robot, model = robot_and_model
    data = mujoco.MjData(model)
    pdata = robot.new_data()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[:] = 0.0
        data.qpos[:6] = q
        mujoco.mj_forward(model, data)
        T = robot.tcp_pose(q)
        np.testing.assert_allclose(data.site(mjcf.TCP_SITE).xpos, T.translation, atol=1e-12)
        np.testing.assert_allclose(data.site(mjcf.TCP_SITE).xmat.reshape(3, 3), T.rotation,
                                   atol=1e-12)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        M_pin = pin.crba(robot.model, pdata, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        # The pad rides on its own slide; with it at rest, the arm block is the rigid tool's.
        np.testing.assert_allclose(M[:6, :6], M_pin, rtol=1e-10, atol=1e-12)
        gravity = pin.computeGeneralizedGravity(robot.model, pdata, q)
        np.testing.assert_allclose(data.qfrc_bias[:6], gravity, rtol=1e-10, atol=1e-10)


def test_jacobian_matches_finite_differences():
    robot = load_robot("ur10")
    q = np.array([0.1, -1.1, 1.6, -2.0, -1.5, 0.4])
    J = robot.tcp_jacobian_world(q)
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        dp = (robot.tcp_pose(q + dq).translation - robot.tcp_pose(q - dq).translation) / (2 * h)
        np.testing.assert_allclose(J[:3, j], dp, atol=1e-8)
