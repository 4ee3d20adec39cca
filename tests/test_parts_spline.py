"""SplineSurface, its footprint and the minimum-curvature fill, against closed forms."""

import numpy as np
import pytest

from planners.parts import SplineSurface, Workpiece
from planners.parts.footprint import GridFootprint, enclosed_holes
from planners.parts.grid_fill import fill_missing
from planners.parts.surface import rectangle_edge_distance


def cubic(x, y):
    """A bicubic polynomial with every term: a cubic spline reproduces it exactly."""
    return (0.05 + 0.1 * x - 0.2 * y + 0.8 * x * x - 0.5 * x * y + 0.6 * y * y + 2.0 * x**3
            - 1.5 * x * x * y + 1.2 * x * y * y - 0.7 * y**3 + 3.0 * x**3 * y**3)


def cubic_derivatives(x, y):
    h_x = 0.1 + 1.6 * x - 0.5 * y + 6.0 * x * x - 3.0 * x * y + 1.2 * y * y + 9.0 * x * x * y**3
    h_y = -0.2 - 0.5 * x + 1.2 * y - 1.5 * x * x + 2.4 * x * y - 2.1 * y * y + 9.0 * x**3 * y * y
    h_xx = 1.6 + 12.0 * x - 3.0 * y + 18.0 * x * y**3
    h_xy = -0.5 - 3.0 * x + 2.4 * y + 27.0 * x * x * y * y
    h_yy = 1.2 + 2.4 * x - 4.2 * y + 18.0 * x**3 * y
    return cubic(x, y), h_x, h_y, h_xx, h_xy, h_yy


@pytest.fixture(scope="module")
def cubic_surface():
    x = np.linspace(-0.12, 0.12, 25)
    y = np.linspace(-0.2, 0.2, 41)
    X, Y = np.meshgrid(x, y)
    return SplineSurface(x, y, cubic(X, Y), np.ones(X.shape, bool))


def test_spline_reproduces_a_bicubic_exactly(cubic_surface):
    """Inside a knot cell a bicubic spline is a polynomial, and an interpolating cubic spline
    reproduces cubics: the tabulated cell polynomials give the closed form's height and
    derivatives over the grid to round-off. The interpolation solve leaves node errors of a
    few ε·max|h| (ε the float epsilon), and a derivative of order k amplifies a node error by
    about 6/Δᵏ (Δ = 10 mm the node spacing; 6 = the cubic spline's second-derivative gain):
    the tolerance of order k is 100·ε·max|h|/Δᵏ, an order of margin above that."""
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-0.12, 0.12, 500), rng.uniform(-0.2, 0.2, 500)
    got = np.array(cubic_surface.derivatives(x, y))
    want = np.array(cubic_derivatives(x, y))
    spacing = 0.01
    scale = 100.0 * np.finfo(float).eps * np.abs(cubic_surface.z_m).max()
    for row, order in enumerate((0, 1, 1, 2, 2, 2)):
        np.testing.assert_allclose(got[row], want[row], rtol=0.0,
                                   atol=scale / spacing**order)


def test_continuation_past_the_grid_is_c2_and_quadratic(cubic_surface):
    """Past the grid each cubic of the tensor product continues as its Taylor parabola at the
    border: height, slopes and curvatures continuous across the border (the differences over
    a 2e-9 m step are that step times a third derivative of < 100 1/m², far below 1e-6), the
    height a parabola along each axis beyond it (its second derivative along that axis
    constant, to round-off: 1e-9 of the ~1 1/m curvatures), and the scalar path agrees."""
    eps = 1e-9
    for x, y, dx, dy in [(0.12, 0.05, 1, 0), (-0.12, -0.1, -1, 0), (0.03, 0.2, 0, 1),
                         (0.12, -0.2, 1, -1)]:
        inner = np.array(cubic_surface.derivatives(x - dx * eps, y - dy * eps))
        outer = np.array(cubic_surface.derivatives(x + dx * eps, y + dy * eps))
        np.testing.assert_allclose(inner, outer, atol=1e-6)
        far = [np.array(cubic_surface.derivatives(x + dx * d, y + dy * d)) for d in (0.05, 0.3)]
        if dx:  # along x beyond the border: h_xx constant
            along = [np.array(cubic_surface.derivatives(x + dx * d, y + dy * 0.05))[3]
                     for d in (0.01, 0.05, 0.3)]
            np.testing.assert_allclose(along, along[0], rtol=0.0, atol=1e-9)
        if dy:  # along y: h_yy constant
            along = [np.array(cubic_surface.derivatives(x + dx * 0.05, y + dy * d))[5]
                     for d in (0.01, 0.05, 0.3)]
            np.testing.assert_allclose(along, along[0], rtol=0.0, atol=1e-9)
        assert np.all(np.isfinite(far[1]))
        np.testing.assert_allclose(cubic_surface.derivatives_at(x + 0.05 * dx, y + 0.05 * dy),
                                   far[0], atol=1e-12)


def test_scalar_and_vector_paths_agree_with_scipy(cubic_surface):
    """``derivatives_at`` (plain floats) and ``derivatives`` run the same Horner sums; both match
    scipy's own B-spline evaluation (derivatives up to second order) to 1e-10, also at the
    knots, where the cell choice may differ by rounding."""
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(-0.12, 0.12, 200), cubic_surface.x_m])
    y = np.concatenate([rng.uniform(-0.2, 0.2, 200), cubic_surface.y_m[:25]])
    vector = np.array(cubic_surface.derivatives(x, y))
    scalar = np.array([cubic_surface.derivatives_at(float(a), float(b))
                       for a, b in zip(x, y, strict=True)]).T
    np.testing.assert_allclose(scalar, vector, atol=1e-10)
    spline = cubic_surface.spline
    scipy_values = np.array([spline.ev(x, y), spline.ev(x, y, dx=1), spline.ev(x, y, dy=1),
                             spline.ev(x, y, dx=2), spline.ev(x, y, dx=1, dy=1),
                             spline.ev(x, y, dy=2)])
    np.testing.assert_allclose(vector, scipy_values, atol=1e-10)
    assert all(isinstance(v, float) for v in cubic_surface.derivatives_at(0.01, 0.02))


def test_smoothing_spline_keeps_the_fast_path_exact():
    """With smoothing the knots are a subset of the nodes; the cell tables still equal scipy's
    spline."""
    rng = np.random.default_rng(2)
    x = np.linspace(0.0, 0.2, 41)
    y = np.linspace(0.0, 0.1, 21)
    X, Y = np.meshgrid(x, y)
    z = 0.03 * np.sin(20 * X) * np.cos(25 * Y) + rng.normal(0, 1e-4, X.shape)
    s = SplineSurface(x, y, z, np.ones(X.shape, bool), smoothing=X.size * 1e-8)
    px, py = rng.uniform(0, 0.2, 300), rng.uniform(0, 0.1, 300)
    vector = np.array(s.derivatives(px, py))
    np.testing.assert_allclose(vector[0], s.spline.ev(px, py), atol=1e-12)
    np.testing.assert_allclose(vector[3], s.spline.ev(px, py, dx=2), atol=1e-8)
    np.testing.assert_allclose(
        np.array([s.derivatives_at(float(a), float(b)) for a, b in zip(px, py, strict=True)]).T,
        vector, atol=1e-9)


def test_rectangle_footprint_edge_distance():
    """A full mask's edge passes through the outermost nodes: inside, the distance is the
    rectangle's exactly (bilinear interpolation of node distances is exact for a distance
    linear along each axis); outside, within one cell."""
    x = np.linspace(-0.1, 0.1, 41)
    y = np.linspace(-0.05, 0.05, 21)
    footprint = GridFootprint(x, y, np.ones((21, 41), bool))
    assert footprint.bounds_m == (-0.1, 0.1, -0.05, 0.05)
    rng = np.random.default_rng(3)
    px, py = rng.uniform(-0.09, 0.09, 400), rng.uniform(-0.045, 0.045, 400)
    near_axis = (np.abs(np.abs(px) - 0.1) < np.abs(np.abs(py) - 0.05) - 0.006) | \
                (np.abs(np.abs(py) - 0.05) < np.abs(np.abs(px) - 0.1) - 0.006)
    np.testing.assert_allclose(footprint.edge_distance_m(px, py)[near_axis],
                               rectangle_edge_distance(px, py, 0.1, 0.05)[near_axis], atol=1e-12)
    qx, qy = rng.uniform(-0.2, 0.2, 400), rng.uniform(-0.1, 0.1, 400)
    np.testing.assert_allclose(footprint.edge_distance_m(qx, qy),
                               rectangle_edge_distance(qx, qy, 0.1, 0.05), atol=5e-3)


def test_disc_footprint_edge_distance_within_a_cell():
    x = np.linspace(-0.12, 0.12, 121)  # 2 mm cells
    X, Y = np.meshgrid(x, x)
    footprint = GridFootprint(x, x, np.hypot(X, Y) <= 0.1)
    rng = np.random.default_rng(4)
    px, py = rng.uniform(-0.12, 0.12, 2000), rng.uniform(-0.12, 0.12, 2000)
    np.testing.assert_allclose(footprint.edge_distance_m(px, py), 0.1 - np.hypot(px, py),
                               atol=2e-3 * np.sqrt(2))
    beyond = footprint.edge_distance_m(np.array([0.13, 0.2, 0.5]), np.array([0.0, 0.2, 0.0]))
    assert np.all(beyond < -0.02) and np.all(np.diff(beyond[[0, 2]]) < 0.0)


def test_fill_reproduces_a_quadratic_in_a_hole():
    """Second differences of a quadratic are constant, so it minimizes the thin-plate energy
    with its own boundary values: the fill of a 3 cm hole is exact to the solver's round-off;
    beyond the data the fill is finite."""
    x = np.linspace(-0.1, 0.1, 101)
    X, Y = np.meshgrid(x, x)
    z = 0.05 - 1.4 * X * X + 0.9 * X * Y + 0.6 * Y * Y + 0.2 * X
    known = (np.hypot(X - 0.02, Y + 0.01) > 0.015) & (np.hypot(X, Y) < 0.09)
    filled = fill_missing(np.where(known, z, np.nan), known, (0.002, 0.002))
    hole = np.hypot(X - 0.02, Y + 0.01) <= 0.015
    np.testing.assert_allclose(filled[hole], z[hole], atol=1e-10)
    np.testing.assert_array_equal(filled[known], z[known])
    assert np.all(np.isfinite(filled))


def test_enclosed_holes_measures_the_largest_disc():
    x = np.linspace(-0.1, 0.1, 201)  # 1 mm cells
    X, Y = np.meshgrid(x, x)
    data = (np.hypot(X - 0.03, Y) > 0.01) & (np.hypot(X + 0.04, Y - 0.02) > 0.02)
    holes = enclosed_holes(data, x, x)
    assert len(holes) == 2  # the grid's border is no hole
    assert holes[0].diameter_m == pytest.approx(0.04, abs=2e-3)
    assert holes[0].centre_m == pytest.approx((-0.04, 0.02), abs=1e-3)
    assert holes[1].diameter_m == pytest.approx(0.02, abs=2e-3)


def test_from_samples_fills_and_stays_smooth_off_the_part():
    """A dome sampled on a disc: outside it the surface is filled, finite and C² (the spline),
    and Newton's closest point from a point well outside the footprint stays finite."""
    x = np.linspace(-0.12, 0.12, 121)
    X, Y = np.meshgrid(x, x)
    R = 0.35
    z = np.sqrt(R * R - X * X - Y * Y) - R + 0.08
    disc = np.hypot(X, Y) <= 0.1
    s = SplineSurface.from_samples(x, x, np.where(disc, z, np.nan))
    assert s.bounds_m == pytest.approx((-0.1, 0.1, -0.1, 0.1), abs=1e-12)
    rng = np.random.default_rng(5)
    px, py = rng.uniform(-0.2, 0.2, 1000), rng.uniform(-0.2, 0.2, 1000)
    assert np.all(np.isfinite(np.array(s.derivatives(px, py))))
    inner = np.hypot(px, py) < 0.095
    np.testing.assert_allclose(s.height(px, py)[inner],
                               (np.sqrt(R * R - px * px - py * py) - R + 0.08)[inner], atol=2e-7)
    wp = Workpiece.placed(s, (0.85, 0.0, 0.05))
    result = wp.closest_point(np.array([0.85 + 0.16, 0.1, 0.2]))
    assert np.all(np.isfinite(result.point_world))


@pytest.mark.parametrize("distance", [0.0, 0.003, -0.001])
def test_closest_point_on_a_spline_of_normal_offset(cubic_surface, distance):
    """Newton on the spline finds the foot of a point offset along the spline's own normal."""
    wp = Workpiece.placed(cubic_surface, (0.8, 0.1, 0.05, 0.02, -0.01, 0.3))
    for x, y in [(0.05, -0.1), (-0.08, 0.12), (0.0, 0.0)]:
        foot, normal = wp.surface_point(x, y)
        result = wp.closest_point(foot + distance * normal)
        np.testing.assert_allclose(result.point_world, foot, atol=1e-11)
        assert result.signed_distance_m == pytest.approx(distance, abs=1e-11)


@pytest.mark.parametrize("bad", ["nan", "shape", "few", "uneven", "smoothing"])
def test_spline_surface_validates(bad):
    x = np.linspace(0.0, 0.1, 11)
    y = np.linspace(0.0, 0.1, 11)
    z = np.zeros((11, 11))
    mask = np.ones((11, 11), bool)
    kwargs = {"x_m": x, "y_m": y, "z_m": z, "footprint": mask}
    if bad == "nan":
        kwargs["z_m"] = np.where(mask, np.nan, 0.0)
    elif bad == "shape":
        kwargs["z_m"] = np.zeros((10, 11))
    elif bad == "few":
        kwargs.update(x_m=x[:3], z_m=z[:, :3], footprint=mask[:, :3])
    elif bad == "uneven":
        kwargs["x_m"] = x ** 1.5
    else:
        kwargs["smoothing"] = -1.0
    with pytest.raises(ValueError):
        SplineSurface(**kwargs)
