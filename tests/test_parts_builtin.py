"""The built-in analytic parts (saddle, dome, cylinder): closed forms, placement, contact."""

import math

import numpy as np
import pytest
from parts_sources import assert_derivatives_match_finite_differences, contact_depth_errors

from planners.parts import (
    BUILTIN_PARTS,
    CylinderSection,
    DomeCap,
    SaddlePanel,
    UnknownPartError,
    builtin_surface,
    default_workpiece,
    load_workpiece,
)
from planners.parts.arc_profile import ArcProfile

NEW_PARTS = ("saddle", "dome", "cylinder")
PAD_RADIUS_M = 0.015


def footprint_grid(surface, n=41, margin_m=0.0):
    x0, x1, y0, y1 = surface.bounds_m
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    inside = surface.inside(X, Y, margin_m)
    return X[inside], Y[inside]


def test_catalog_lists_the_new_parts():
    assert set(NEW_PARTS) <= set(BUILTIN_PARTS)
    assert isinstance(builtin_surface("saddle"), SaddlePanel)
    assert isinstance(builtin_surface("dome"), DomeCap)
    assert isinstance(builtin_surface("cylinder"), CylinderSection)
    with pytest.raises(UnknownPartError, match="built-in parts: .*dome"):
        builtin_surface("teapot")


@pytest.mark.parametrize("name", NEW_PARTS)
def test_derivatives_match_finite_differences(name):
    """Central differences, step 1e-6 m: truncation ~h² h''' and rounding ~1e-16/h, so 1e-8 on
    slopes and 1e-6 1/m on curvatures; points inside, near the edge and off the part (the
    continuation beyond the footprint)."""
    g = builtin_surface(name)
    x0, x1, y0, y1 = g.bounds_m
    points = [(0.3 * x0, 0.2 * y1), (0.9 * x1, 0.8 * y0), (0.0, 0.0), (1.3 * x1, 0.5 * y1),
              (1.6 * x0, 1.4 * y0)]
    assert_derivatives_match_finite_differences(g, points, scalar_atol=1e-13)


def test_arc_continuation_is_c2_and_finite_past_the_circle():
    """At the blend abscissa the arc and its parabola agree in f, f', f'' (to the rounding of
    a few ulps), and the profile stays finite beyond u = R where √(R² − u²) ends."""
    p = ArcProfile(0.3, 0.2)
    eps = 1e-9
    below = np.array(p.values(np.array([0.2 - eps, -0.2 + eps])))
    above = np.array(p.values(np.array([0.2 + eps, -0.2 - eps])))
    np.testing.assert_allclose(below, above, atol=1e-7)
    far = np.array(p.values(np.array([0.3, 0.5, -2.0])))
    assert np.all(np.isfinite(far))
    for u in (0.1, 0.25, -0.7):
        np.testing.assert_allclose(p.values_at(u), np.array(p.values(u)), atol=1e-15)


@pytest.mark.parametrize("name", NEW_PARTS)
def test_part_is_sized_and_curved_for_the_pad(name):
    """Footprint a few tenths of a metre, top 0.05-0.1 m above the part origin, every principal
    curvature radius over the footprint at least 0.3 m: 20 pad radii."""
    g = builtin_surface(name)
    x0, x1, y0, y1 = g.bounds_m
    assert 0.2 <= max(x1 - x0, y1 - y0) <= 0.6
    x, y = footprint_grid(g)
    heights = g.height(x, y)
    assert 0.05 <= heights.max() <= 0.1 and heights.min() > 0.0
    k1, k2 = g.principal_curvatures(x, y)
    assert np.max(np.maximum(np.abs(k1), np.abs(k2))) <= 1.0 / (20 * PAD_RADIUS_M) + 1e-12


def test_curvature_signs_are_the_shapes():
    """Dome: both principal curvatures −1/R (convex); cylinder: −1/R across, 0 along; saddle:
    one of each sign. Closed forms at the centre."""
    k1, k2 = DomeCap().principal_curvatures(0.0, 0.0)
    assert k1 == pytest.approx(-1 / 0.35) and k2 == pytest.approx(-1 / 0.35)
    k1, k2 = CylinderSection().principal_curvatures(0.0, 0.1)
    assert k1 == pytest.approx(0.0, abs=1e-12) and k2 == pytest.approx(-1 / 0.3)
    k1, k2 = SaddlePanel().principal_curvatures(0.0, 0.0)
    assert k1 == pytest.approx(1 / 0.6) and k2 == pytest.approx(-1 / 0.5)


def test_dome_edge_distance_is_the_disc():
    g = DomeCap()
    assert g.edge_distance_m(0.0, 0.0) == pytest.approx(0.18)
    assert g.edge_distance_m(0.3, 0.4) == pytest.approx(0.18 - 0.5)


@pytest.mark.parametrize("name", NEW_PARTS)
@pytest.mark.parametrize("distance", [0.0, 0.004, -0.002, 0.03])
def test_closest_point_of_normal_offset(name, distance):
    """A point offset along the normal projects back onto its foot (Newton, to 1e-12 m)."""
    wp = default_workpiece("ur10", name).displaced([0.004, -0.003, 0.002], [0.01, -0.02, 0.03])
    x0, x1, y0, y1 = wp.surface.bounds_m
    for fx, fy in [(0.4, -0.6), (-0.5, 0.45), (0.0, 0.0)]:
        x, y = 0.5 * (x0 + x1) + 0.5 * fx * (x1 - x0), 0.5 * (y0 + y1) + 0.5 * fy * (y1 - y0)
        foot, normal = wp.surface_point(x, y)
        result = wp.closest_point(foot + distance * normal)
        np.testing.assert_allclose(result.point_world, foot, atol=1e-12)
        np.testing.assert_allclose(result.normal_world, normal, atol=1e-12)
        assert result.signed_distance_m == pytest.approx(distance, abs=1e-12)


@pytest.mark.parametrize("name", NEW_PARTS)
def test_load_workpiece_places_built_ins(name):
    wp = load_workpiece(name)
    np.testing.assert_allclose(wp.p_world_workpiece, [0.85, 0.0, 0.05])
    wp5 = load_workpiece(name, (0.5, 0.0, 0.05, 0.0, 0.0, math.pi / 2), robot_name="ur5")
    np.testing.assert_allclose(wp5.R_world_workpiece @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                               atol=1e-15)
    assert wp.name == name


@pytest.mark.parametrize("robot_name", ["ur10", "ur5"])
@pytest.mark.parametrize("name", NEW_PARTS)
def test_weave_on_each_part_is_reachable(robot_name, name):
    """The weave's waypoints on each new part at the robot's default placement all have an IK
    solution (joint_waypoints raises otherwise)."""
    from planners.programs import weave_waypoints
    from planners.robot import load_robot

    robot = load_robot(robot_name)
    waypoints = weave_waypoints(robot, 12, default_workpiece(robot_name, name))
    assert np.asarray(waypoints.q).shape == (12, 6)


@pytest.mark.parametrize("name", NEW_PARTS)
def test_heightfield_contacts_lie_on_the_analytic_surface(name):
    """The pad pressed 0.3 mm into the analytic surface: MuJoCo's deepest contact reports that
    depth to the heightfield's chord error (≤ 30 µm by its resolution rule) plus round-off:
    within 0.05 mm."""
    from planners.robot import load_robot
    from surface_finish_env import mjcf

    robot = load_robot("ur10")
    wp = default_workpiece("ur10", name)
    errors = contact_depth_errors(mjcf.build_model(robot, wp), robot, wp, 3e-4)
    assert np.abs(errors).max() <= 5e-5
