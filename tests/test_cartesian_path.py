"""Arc-length path (Algorithm 1): speed, whole-path projection, bad input."""

import dataclasses

import numpy as np
import pytest

from planners.cartesian_path import ArcLengthPath, rest_end_reversals
from planners.errors import PlanningError


def helix_points(n: int = 44) -> np.ndarray:
    t = np.linspace(0.0, 1.5 * np.pi, n)
    return np.stack([0.8 + 0.1 * np.cos(t), 0.1 * np.sin(t), 0.05 + 0.03 * t], axis=1)


@pytest.fixture(scope="module")
def path() -> ArcLengthPath:
    pts = helix_points()
    axes = np.tile([0.0, 0.0, -1.0], (len(pts), 1))
    return ArcLengthPath.from_points(pts, 0.15, n_segments=880, tool_axes_world=axes)


def test_speed_is_constant_along_the_path(path):
    s = np.linspace(0.0, path.duration_s, 7919)
    speed = np.linalg.norm(path.tangent(s), axis=1)
    np.testing.assert_allclose(speed, 0.15, atol=1e-6)  # |dP̄/ds̄| = v_d (eq. 16)


def test_length_matches_analytic_helix(path):
    # helix of radius 0.1 and pitch 0.03 per rad over 1.5 pi: L = 1.5 pi sqrt(0.1^2 + 0.03^2)
    expected = 1.5 * np.pi * np.hypot(0.1, 0.03)
    # the cubic spline through 44 samples deviates from the helix by O(h^4)
    assert path.length_m == pytest.approx(expected, rel=1e-5)
    assert path.duration_s == pytest.approx(path.length_m / 0.15, rel=1e-12)


@pytest.mark.parametrize("s_bar", [0.4, 1.7, 3.0])
@pytest.mark.parametrize("offset", [0.0005, 0.004])
def test_projection_of_normal_offset_returns_foot_point(path, s_bar, offset):
    foot = path.position(s_bar)
    tangent = path.unit_tangent(s_bar)
    normal = np.cross(tangent, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    query = foot + offset * normal
    result = path.project(query)
    # chord tabulation at 0.5 mm: sagitta h^2 / (8 R) < 1e-6 m for R = 0.1 m
    np.testing.assert_allclose(result.point_world, foot, atol=2e-6)
    assert result.scaled_arc_length == pytest.approx(s_bar, abs=2e-6 / 0.15 * 10)
    assert result.distance_m == pytest.approx(offset, abs=1e-6)


def test_whole_path_projection_finds_the_nearer_leg():
    # A path that comes back near itself: a hairpin. The query is near both legs; without a
    # hint (the windowed projection is tested in test_controller_converging_path.py) the
    # nearer one wins.
    leg1 = np.stack([np.linspace(0.0, 0.2, 30), np.zeros(30), np.zeros(30)], axis=1)
    turn = np.stack([0.2 + 0.005 * np.sin(np.linspace(0, np.pi, 12)),
                     0.005 - 0.005 * np.cos(np.linspace(0, np.pi, 12)), np.zeros(12)], axis=1)
    leg2 = np.stack([np.linspace(0.2, 0.0, 30), np.full(30, 0.01), np.zeros(30)], axis=1)
    pts = np.concatenate([leg1[:-1], turn, leg2[1:]])
    path = ArcLengthPath.from_points(pts, 0.1)
    query = np.array([0.1, 0.006, 0.0])  # 4 mm from leg 2, 6 mm from leg 1
    global_best = path.project(query)
    assert global_best.point_world[1] == pytest.approx(0.01, abs=1e-4)


def test_table_is_built_once_and_the_path_stays_frozen(path):
    """The projection table is a cached property: one build per path, the fields immutable."""
    assert path._table is path._table
    assert path._scalar_table is path._scalar_table
    with pytest.raises(dataclasses.FrozenInstanceError):
        path.speed_mps = 1.0


@pytest.mark.parametrize(
    "points, speed, message",
    [
        (np.zeros((1, 3)), 0.1, "shape"),
        (np.array([[0, 0, 0], [1, 0, 0], [1, 0, np.nan]]), 0.1, "non-finite"),
        (np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0]]), 0.1, "coincide"),
        (np.array([[0, 0, 0], [1, 0, 0]]), -1.0, "speed"),
    ],
)
def test_bad_input_raises(points, speed, message):
    with pytest.raises(PlanningError, match=message):
        ArcLengthPath.from_points(np.asarray(points, dtype=float), speed)


def _line_with_reversals(back_start_m: float, back_end_m: float) -> np.ndarray:
    """0.2 mm samples along x from rest to rest, first backing up ``back_start_m`` and at the
    end running ``back_end_m`` past the last sample and back (a time-optimal rest ramp)."""
    s = np.arange(0.0, 0.05, 2e-4)
    back = np.linspace(0.0, -back_start_m, 8)[1:]
    over = np.linspace(0.05, 0.05 + back_end_m, 8)
    x = np.concatenate([[0.0], back, s[s > -back_start_m][1:] if back_start_m else s[1:],
                        over, over[::-1][1:]])
    return np.stack([x, 1e-3 * np.sin(30.0 * x), np.zeros_like(x)], axis=1)


def test_rest_end_reversals_start_where_the_forward_motion_begins():
    points = _line_with_reversals(6e-4, 3e-4)
    keep = rest_end_reversals(points)
    kept = points[keep]
    # the kept samples start at the farthest point behind and stop at the farthest ahead
    assert kept[0, 0] == pytest.approx(points[:, 0].min())
    assert kept[-1, 0] == pytest.approx(points[:, 0].max())
    # and advance monotonically at both ends (no cusp left for Algorithm 1)
    assert np.all(np.diff(kept[:20, 0]) > 0.0) and np.all(np.diff(kept[-20:, 0]) > 0.0)
    path = ArcLengthPath.from_points(kept, 0.2)
    t = path.unit_tangent(np.linspace(0.0, path.duration_s, 200))
    assert np.all(t[:, 0] > 0.9)


def test_rest_end_reversals_keep_a_path_that_does_not_reverse():
    points = helix_points()
    assert rest_end_reversals(points) == slice(0, len(points))
