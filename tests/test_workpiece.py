"""The blade's analytic surface and its heightfield collision shape."""

import mujoco
import numpy as np
import pytest
from parts_sources import assert_derivatives_match_finite_differences, press_pad

from planners.parts import BladeGeometry, default_workpiece
from planners.programs import DEFAULT_SEED_Q
from planners.robot import load_robot
from surface_finish_env import mjcf


def test_gradient_and_hessian_match_finite_differences():
    assert_derivatives_match_finite_differences(
        BladeGeometry(), [(0.03, 0.1), (-0.07, -0.2), (0.0, 0.25)], scalar_atol=1e-14)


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
        q = press_pad(robot, model, data, foot, normal, depth, q)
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
