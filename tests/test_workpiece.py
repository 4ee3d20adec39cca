"""The blade's analytic surface and its heightfield collision shape."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from planners.inverse_kinematics import solve_tcp_ik
from planners.parts import BladeGeometry, default_workpiece
from planners.programs import DEFAULT_SEED_Q, FinishingPath
from planners.robot import load_robot
from surface_finish_env import mjcf

TRAVEL_WORLD = np.array([[0.0, -1.0, 0.0]])  # the tool's y axis, made normal to z


def test_gradient_and_hessian_match_finite_differences():
    g = BladeGeometry()
    h = 1e-6
    for x, y in [(0.03, 0.1), (-0.07, -0.2), (0.0, 0.25)]:
        h_x, h_y = g.gradient(x, y)
        assert h_x == pytest.approx((g.height(x + h, y) - g.height(x - h, y)) / (2 * h), abs=1e-8)
        assert h_y == pytest.approx((g.height(x, y + h) - g.height(x, y - h)) / (2 * h), abs=1e-8)
        h_xx, h_xy, h_yy = g.hessian(x, y)
        grad = lambda a, b: np.array(g.gradient(a, b))  # noqa: E731
        np.testing.assert_allclose([h_xx, h_xy], (grad(x + h, y) - grad(x - h, y)) / (2 * h),
                                   atol=1e-6)
        assert h_yy == pytest.approx((grad(x, y + h) - grad(x, y - h))[1] / (2 * h), abs=1e-6)
        np.testing.assert_allclose(g.derivatives_at(x, y),
                                   [g.height(x, y), h_x, h_y, h_xx, h_xy, h_yy], atol=1e-14)


def test_blade_is_concave_somewhere():
    """A convex mesh hull would be wrong on this part: the surface has both curvature signs."""
    g = BladeGeometry()
    x, y = np.meshgrid(np.linspace(-0.1, 0.1, 21), np.linspace(-0.28, 0.28, 21))
    h_xx, h_xy, h_yy = g.hessian(x, y)
    gaussian = h_xx * h_yy - h_xy**2
    assert gaussian.min() < 0.0 < (-h_xx).max()


@pytest.mark.parametrize("distance", [0.0, 0.004, -0.002, 0.03])
def test_closest_point_of_normal_offset(distance):
    wp = default_workpiece("ur10").displaced([0.004, -0.003, 0.002], [0.01, -0.02, 0.03])
    for x, y in [(0.05, -0.2), (-0.06, 0.15), (0.0, 0.0)]:
        foot, normal = wp.surface_point(x, y)
        result = wp.closest_point(foot + distance * normal)
        np.testing.assert_allclose(result.point_world, foot, atol=1e-12)
        np.testing.assert_allclose(result.normal_world, normal, atol=1e-12)
        assert result.signed_distance_m == pytest.approx(distance, abs=1e-12)


def test_heightfield_contacts_lie_on_the_analytic_surface():
    """Press the pad 0.3 mm into the nominal surface at random points: MuJoCo's deepest
    contact must report that depth. Piecewise-linear cells of 1.9 x 4.7 mm on curvatures of
    at most ~6 1/m give a chord error h'' d^2 / 8 of a few µm; 10 µm bounds it."""
    robot = load_robot("ur10")
    workpiece = default_workpiece("ur10")
    model = mjcf.build_model(robot, workpiece)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    q = DEFAULT_SEED_Q
    depth = 3e-4
    for _ in range(10):
        x, y = rng.uniform(-0.08, 0.08), rng.uniform(-0.25, 0.25)
        foot, normal = workpiece.surface_point(x, y)
        R = FinishingPath.along(foot[None], normal[None], TRAVEL_WORLD).R_world_tool[0]
        q = solve_tcp_ik(robot, pin.SE3(R, foot - depth * normal), q).q
        data.qpos[:] = 0.0
        data.qpos[:6] = q
        mujoco.mj_forward(model, data)
        assert data.ncon > 0
        deepest = min(data.contact[i].dist for i in range(data.ncon))
        assert deepest == pytest.approx(-depth, abs=1e-5)
        # every contact normal passes through the pad centre: no spurious torque
        centre = data.geom(mjcf.PAD_GEOM).xpos
        for i in range(data.ncon):
            c = data.contact[i]
            to_centre = centre - c.pos
            cross = np.cross(to_centre / np.linalg.norm(to_centre), c.frame[:3])
            assert np.linalg.norm(cross) < 1e-6


def test_heightfield_samples_the_surface():
    wp = default_workpiece("ur10")
    data, size, z_offset = wp.heightfield(33, 17)
    assert data.min() == 0.0 and data.max() == 1.0
    x = np.linspace(-size[0], size[0], 17)
    y = np.linspace(-size[1], size[1], 33)
    heights = z_offset + data * size[2]
    np.testing.assert_allclose(heights, wp.surface.height(x[None, :], y[:, None]), atol=1e-12)
