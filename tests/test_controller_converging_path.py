"""Projection (eq. 20), DC (21) and the converging path with its tangent (22-23).

The fast evaluator restates the spline's own polynomials, so it must agree with scipy to
rounding (1e-13 m). The local projection is a Newton solve on the spline itself (optimality
|DC·t̂| < 1e-10 m); ``ArcLengthPath.project`` interpolates a 0.5 mm table with < 1 µm error, so
the two agree to 1 µm / v_d = 2e-5 s in s̄ and 1 µm in distance. Finite differences of eq. 22
use h = 1e-4 s: truncation ~h² |d³Q/ds̄³| ~ 1e-9 for t and ~1e-6 for Q''.
"""

from __future__ import annotations

import numpy as np
import pytest
from controller_harness import Surface, weave_path

from planners.cartesian_path import ArcLengthPath
from planners.controller.converging_path import (
    PROJECTION_WINDOW_M,
    averaged_path_derivatives,
    converging_path_curvature,
    converging_path_point,
    converging_path_state,
    converging_path_tangent,
    distance_vector,
    project_onto_path,
    travel_chord,
)
from planners.controller.gains import ControllerGains
from planners.controller.path_evaluator import PathEvaluator

BETA = -2.5  # [1/s]


@pytest.fixture(scope="module")
def path() -> ArcLengthPath:
    return weave_path(Surface())


def test_evaluator_matches_spline(path):
    ev = PathEvaluator(path)
    for s in np.linspace(-0.5, path.duration_s + 0.5, 57):  # includes knots and clipping
        sample = ev.sample(s)
        np.testing.assert_allclose(sample.position_world, path.position(s), rtol=0, atol=1e-13)
        np.testing.assert_allclose(sample.tangent_world, path.tangent(s), rtol=0, atol=1e-13)
        np.testing.assert_allclose(sample.tangent_derivative_world, path.tangent_derivative(s),
                                   rtol=0, atol=1e-11)
        axis = ev.tool_axis(s)
        np.testing.assert_allclose(axis.axis_world, path.tool_axis(s), atol=1e-14)
        np.testing.assert_allclose(ev.tool_axis_floats(s), path.tool_axis(s), atol=1e-14)
    # dn/ds̄ against a central difference of the normalized axis spline
    h = 1e-6
    for s in (0.7, 2.9, 5.1):
        fd = (path.tool_axis(s + h) - path.tool_axis(s - h)) / (2 * h)
        np.testing.assert_allclose(ev.tool_axis(s).axis_rate_world, fd, atol=1e-7)


def test_local_projection_matches_global(path):
    ev = PathEvaluator(path)
    rng = np.random.default_rng(0)
    for s in rng.uniform(0.2, path.duration_s - 0.2, 20):
        p = path.position(s) + rng.normal(scale=0.003, size=3)
        reference = path.project(p)
        local = project_onto_path(ev, p, s + rng.uniform(-0.05, 0.05), window_s=0.2)
        assert abs(local - reference.scaled_arc_length) < 2e-5
        assert abs(np.linalg.norm(p - path.position(local)) - reference.distance_m) < 1e-6
        # first-order optimality: DC normal to the tangent
        dc = distance_vector(p, path.position(local))
        assert abs(dc @ path.unit_tangent(local)) < 1e-10


def test_projection_disambiguated_by_travelled_arc_length():
    # A hairpin: out along +x at y = 0, back along -x at y = 6 mm.
    x = np.linspace(0.0, 0.1, 11)
    turn = 0.003 * np.array([np.sin(a) for a in np.linspace(0, np.pi, 9)[1:-1]])
    out = np.column_stack((0.8 + x, np.zeros_like(x), np.full_like(x, 0.1)))
    bend = np.column_stack((0.9 + turn, 0.003 - 0.003 * np.cos(np.linspace(0, np.pi, 9)[1:-1]),
                            np.full_like(turn, 0.1)))
    back = out[::-1] + np.array([0.0, 0.006, 0.0])
    path = ArcLengthPath.from_points(np.vstack((out, bend, back)), 0.05)
    ev = PathEvaluator(path)
    p = np.array([0.85, 0.0035, 0.1])  # closer to the return leg (2.5 mm) than the outward leg
    s_out = 0.05 / 0.05  # the outward leg passes x = 0.85 at s = 0.05 m
    global_s = project_onto_path(ev, p)
    assert global_s > path.duration_s / 2  # unhinted: the nearer return leg
    assert abs(global_s - path.project(p).scaled_arc_length) < 2e-5  # polished table search
    local = project_onto_path(ev, p, s_out, window_s=0.2)
    assert abs(path.position(local)[1]) < 1e-6  # hinted: stays on the outward leg (y = 0)
    assert abs(local - s_out) < 1e-3


def test_one_projection_window_default(path):
    """The window is one parameter: the controllers' default and ``project_onto_path``'s. A tool
    30 mm ahead of the hint is followed by exactly the window's arc length per call."""
    assert ControllerGains().projection_window_m == PROJECTION_WINDOW_M
    ev = PathEvaluator(path)
    s_c = 2.0
    ahead = path.position(s_c + 0.030 / path.speed_mps)
    step_s = project_onto_path(ev, ahead, s_c) - s_c
    assert step_s == pytest.approx(PROJECTION_WINDOW_M / path.speed_mps, rel=1e-12)


def test_converging_path_passes_through_tool_and_decays(path):
    s_c = 2.0
    dc = np.array([0.0, 0.0, 0.0]) + 0.004 * np.cross(path.unit_tangent(s_c), [0, 0, 1])
    q_at_tool = converging_path_point(path, s_c, s_c, dc, BETA)
    np.testing.assert_allclose(q_at_tool, path.position(s_c) + dc, atol=1e-15)
    later = converging_path_point(path, s_c + 1.0, s_c, dc, BETA)
    np.testing.assert_allclose(later - path.position(s_c + 1.0), dc * np.exp(BETA), atol=1e-15)


def test_converging_tangent_points_back(path):
    ev = PathEvaluator(path)
    s_c = 3.0
    lateral = np.cross(path.unit_tangent(s_c), path.tool_axis(s_c))
    p = path.position(s_c) + 0.005 * lateral
    state = converging_path_state(ev, p, s_c + 0.01, 0.2, BETA)
    dc = state.dc_world
    assert np.linalg.norm(dc) == pytest.approx(0.005, rel=1e-3)
    t = state.tangent_world
    # eq. 23: the compensation is β_s DC, pointing back to the path with magnitude β_s |DC|
    assert t @ dc < 0.0
    assert (t - path.tangent(state.scaled_arc_length)) @ dc / np.linalg.norm(dc) == (
        pytest.approx(BETA * np.linalg.norm(dc), rel=1e-12))
    np.testing.assert_allclose(
        converging_path_tangent(path.tangent(state.scaled_arc_length), dc, BETA), t, atol=1e-15)
    # t and Q'' are dQ/ds̄ and d²Q/ds̄² at s̄_c (central differences of eq. 22)
    h = 1e-4
    q = [converging_path_point(path, state.scaled_arc_length + k * h, state.scaled_arc_length,
                               dc, BETA) for k in (-1, 0, 1)]
    np.testing.assert_allclose((q[2] - q[0]) / (2 * h), t, rtol=0, atol=1e-8)
    np.testing.assert_allclose((q[2] - 2 * q[1] + q[0]) / h**2, state.curvature_world, atol=1e-5)
    np.testing.assert_allclose(converging_path_curvature(
        path.tangent_derivative(state.scaled_arc_length), dc, BETA), state.curvature_world,
        atol=1e-12)


def test_normal_component_left_to_force_loop(path):
    ev = PathEvaluator(path)
    s_c = 3.0
    n = path.tool_axis(s_c)
    p = path.position(s_c) + 0.0025 * n + 0.001 * np.cross(path.unit_tangent(s_c), n)
    state = converging_path_state(ev, p, s_c, 0.2, BETA, normal_world=n)
    assert abs(state.dc_motion_world @ n) < 1e-15
    assert state.dc_world @ n == pytest.approx(0.0025, rel=1e-3)
    np.testing.assert_allclose(state.tangent_world - state.path_tangent_world,
                               BETA * state.dc_motion_world, atol=1e-15)


def test_invalid_inputs(path):
    with pytest.raises(ValueError, match="beta_s"):
        converging_path_tangent(np.ones(3), np.zeros(3), 0.5)
    with pytest.raises(ValueError, match="finite"):
        distance_vector(np.array([np.nan, 0, 0]), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        project_onto_path(PathEvaluator(path), np.array([0.8, np.inf, 0.1]))


def test_averaged_path_is_consistent_and_tends_to_the_point_values(path):
    """P̃' and P̃'' of the moving average (reference filter): the point values at h = 0, within
    O(h²) of them on a smooth path, P̃'' the exact rate of P̃' (central difference of P̃',
    h_fd = 1e-4 s, truncation ~1e-8), and the window clipped at the path's start."""
    ev = PathEvaluator(path)
    s_c = 3.0
    for h in (0.0, -1.0):
        t, a = averaged_path_derivatives(ev, s_c, h)
        np.testing.assert_allclose(t, path.tangent(s_c), atol=1e-15)
        np.testing.assert_allclose(a, path.tangent_derivative(s_c), atol=1e-12)
    h = 0.1
    t, a = averaged_path_derivatives(ev, s_c, h)
    np.testing.assert_allclose(t, (path.position(s_c + h) - path.position(s_c - h)) / (2 * h),
                               atol=1e-15)
    assert np.linalg.norm(t - path.tangent(s_c)) < 0.01 * np.linalg.norm(path.tangent(s_c))
    assert np.linalg.norm(a - path.tangent_derivative(s_c)) < 0.05 * np.linalg.norm(a)
    d = 1e-4
    rate = (averaged_path_derivatives(ev, s_c + d, h)[0]
            - averaged_path_derivatives(ev, s_c - d, h)[0]) / (2 * d)
    np.testing.assert_allclose(rate, a, atol=1e-7)
    t0, _ = averaged_path_derivatives(ev, 0.0, h)
    np.testing.assert_allclose(t0, (path.position(h) - path.position(0.0)) / h, atol=1e-15)


def test_averaged_path_spreads_a_corner_over_the_window():
    """Through a polyline corner (turn 30° at 0.26 m/s, rounded by the spline over ~1 mm) the
    point |P̄''| / v_d² is hundreds of 1/m; the averaged one is the turn over the window's
    arc length, as the tool can follow it."""
    speed, turn = 0.26, np.radians(30.0)
    a = np.linspace(0.0, 0.05, 51)[:, None] * np.array([1.0, 0.0, 0.0])
    b = np.linspace(0.001, 0.05, 50)[:, None] * np.array([np.cos(turn), np.sin(turn), 0.0])
    corner = ArcLengthPath.from_points(np.vstack((a, a[-1] + b)), speed)
    ev = PathEvaluator(corner)
    s_corner = 0.05 / speed
    s = np.linspace(s_corner - 0.01, s_corner + 0.01, 401)
    point = np.linalg.norm(corner.tangent_derivative(s), axis=1).max() / speed**2
    assert point > 200.0  # [1/m]
    h = 0.1
    _, mean = averaged_path_derivatives(ev, s_corner, h)
    # |mean P̄''| = |P̄'(s̄+h) - P̄'(s̄-h)| / 2h = 2 v_d sin(turn / 2) / 2h: a turn over 2 h v_d
    assert np.linalg.norm(mean) == pytest.approx(speed * 2 * np.sin(turn / 2) / (2 * h),
                                                 rel=0.02)


def test_travel_chord_is_the_secant_ahead(path):
    ev = PathEvaluator(path)
    s_c, span = 3.0, 0.022
    np.testing.assert_allclose(travel_chord(ev, s_c, span),
                               (path.position(s_c + span) - path.position(s_c)) / span,
                               atol=1e-15)
    np.testing.assert_allclose(travel_chord(ev, s_c, 0.0), path.tangent(s_c), atol=1e-15)
    end = path.duration_s
    np.testing.assert_allclose(travel_chord(ev, end, span),
                               (path.position(end) - path.position(end - span)) / span,
                               atol=1e-15)
    state = converging_path_state(ev, path.position(s_c), s_c, 0.2, BETA, travel_span_s=span)
    np.testing.assert_allclose(state.travel_world,
                               travel_chord(ev, state.scaled_arc_length, span)
                               + BETA * state.dc_motion_world, atol=1e-15)
    plain = converging_path_state(ev, path.position(s_c), s_c, 0.2, BETA)
    np.testing.assert_array_equal(plain.travel_world, plain.tangent_world)


def test_tool_axis_averaged(path):
    ev = PathEvaluator(path)
    s_c = 3.0
    point = ev.tool_axis(s_c)
    same = ev.tool_axis_averaged(s_c, 0.0)
    np.testing.assert_array_equal(same.axis_world, point.axis_world)
    np.testing.assert_array_equal(same.axis_rate_world, point.axis_rate_world)
    mean = ev.tool_axis_averaged(s_c, 0.1)
    np.testing.assert_array_equal(mean.axis_world, point.axis_world)
    assert abs(mean.axis_rate_world @ mean.axis_world) < 1e-15
    assert np.linalg.norm(mean.axis_rate_world - point.axis_rate_world) < 0.05 * np.linalg.norm(
        point.axis_rate_world)
