"""The converging path planner (docs/paper.md §5, eqs. 20-23), world frame, SI units.

s̄ = s / v_d is the scaled arc length [s] of ``ArcLengthPath``: a tool moving at v_d along P̄
advances s̄ at 1 s/s, so β_s is a rate in [1/s] and DC decays like exp(β_s t).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import isfinite

import numpy as np

from planners.cartesian_path import ArcLengthPath
from planners.controller.path_evaluator import PathEvaluator

PROJECTION_WINDOW_M = 0.01
"""Arc length [m] searched each side of the last s̄_c by the tracking projection (eq. 20): the
default of ``ControllerGains.projection_window_m`` and the env's path state. Far more than one
control step's travel (2 mm at 0.26 m/s and 125 Hz), far less than the gap between the passes of
a weave."""


def project_onto_path(
    evaluator: PathEvaluator,
    p_world: np.ndarray,
    scaled_arc_length_hint: float | None = None,
    window_s: float | None = None,
) -> float:
    """s̄_c [s] of the reference p_d = P̄(s̄_c) for the tool position ``p_world`` [m] (eq. 20).

    With ``scaled_arc_length_hint`` (the s̄ already travelled [s]) only ``hint ± window_s``
    (default ``PROJECTION_WINDOW_M / v_d``) is searched, by Newton on the spline
    (``PathEvaluator.project_local``), so the reference cannot jump to another pass of a path
    that comes near itself. Without it (at the start) the whole path is searched on a 0.5 mm
    table (``ArcLengthPath.project``) and the result polished the same way. The one projection
    of the project: the controllers' and the env's path state both call it.
    """
    if window_s is None:
        window_s = PROJECTION_WINDOW_M / evaluator.path.speed_mps
    if scaled_arc_length_hint is None:
        p = _finite_vector(p_world, "p_world")
        scaled_arc_length_hint = evaluator.path.project(p).scaled_arc_length
    return evaluator.project_local(p_world, scaled_arc_length_hint, window_s)


def distance_vector(p_current_world: np.ndarray, p_reference_world: np.ndarray) -> np.ndarray:
    """DC = p_c - p_d [m] (eq. 21): from the reference on the path to the tool."""
    return _finite_vector(p_current_world, "p_current_world") - _finite_vector(
        p_reference_world, "p_reference_world")


def converging_path_point(
    path: ArcLengthPath, scaled_arc_length: float, scaled_arc_length_current: float,
    dc_world: np.ndarray, beta_s: float,
) -> np.ndarray:
    """Q(s̄) = P̄(s̄) + DC exp(β_s (s̄ - s̄_c)) [m] (eq. 22): P̄ translated by a decaying DC."""
    _check_beta(beta_s)
    decay = np.exp(beta_s * (scaled_arc_length - scaled_arc_length_current))
    return path.position(scaled_arc_length) + _finite_vector(dc_world, "dc_world") * decay


def converging_path_tangent(
    tangent_world: np.ndarray, dc_world: np.ndarray, beta_s: float
) -> np.ndarray:
    """t = dQ/ds̄ at s̄_c = P̄'(s̄_c) + β_s DC [m/s] (eq. 23): desired tangent + compensation."""
    _check_beta(beta_s)
    return _finite_vector(tangent_world, "tangent_world") + beta_s * _finite_vector(
        dc_world, "dc_world")


def converging_path_curvature(
    tangent_derivative_world: np.ndarray, dc_world: np.ndarray, beta_s: float
) -> np.ndarray:
    """d²Q/ds̄² at s̄_c = P̄''(s̄_c) + β_s² DC [m/s²]: how t turns along Q (for ε_j, eqs. 27-28)."""
    _check_beta(beta_s)
    return _finite_vector(tangent_derivative_world, "tangent_derivative_world") + (
        beta_s * beta_s) * _finite_vector(dc_world, "dc_world")


def averaged_path_derivatives(
    evaluator: PathEvaluator, scaled_arc_length: float, half_width_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """(P̃'(s̄) [m/s], P̃''(s̄) [m/s²]) of the path averaged over s̄ ± ``half_width_s`` [s].

    P̃(s̄) is the mean of P̄ over the window, so exactly (no quadrature)
    P̃' = (P̄(s̄ + h) - P̄(s̄ - h)) / 2h and P̃'' = (P̄'(s̄ + h) - P̄'(s̄ - h)) / 2h: the mean
    tangent and the mean of P̄'' over the window, i.e. the turn of the tangent spread over 2h.
    Near the path's ends the window is clipped to the path. ``half_width_s`` <= 0: the point
    values P̄'(s̄), P̄''(s̄) of the paper.

    Why (beyond the paper): eqs. 23 and 27-28 use P̄' and P̄'' at the one point s̄_c of each
    control period. On a path that turns within a few mm (the optimizer's dense FK path: corners
    of ~5 mm radius, |P̄''| / v_d² up to 190 1/m inside and > 1000 1/m at its slow ends) the point
    values alias: the tool covers ~2 mm per period, and a curvature spike sampled once commands
    a turn many times what the path turns between two samples. The orientation loop, critically
    damped at k_p / 2, cannot follow geometry shorter than its time constant 2 / k_p anyway; the
    average over that length keeps what it can follow. P̃'' is the exact rate of P̃', so on a
    smooth path the errors of eqs. 27-29 still stay at zero (P̃ differs from P̄ by O(h² P̄'')).
    """
    if half_width_s <= 0.0:
        _, v = evaluator.sample_floats(scaled_arc_length)
        return np.array(v[3:6]), np.array(v[6:9])
    lo = max(0.0, scaled_arc_length - half_width_s)
    hi = min(evaluator.duration_s, scaled_arc_length + half_width_s)
    _, a = evaluator.sample_floats(lo)
    _, b = evaluator.sample_floats(hi)
    inv = 1.0 / (hi - lo)
    return ((np.array(b[0:3]) - np.array(a[0:3])) * inv,
            (np.array(b[3:6]) - np.array(a[3:6])) * inv)


def travel_chord(evaluator: PathEvaluator, scaled_arc_length: float, span_s: float) -> np.ndarray:
    """(P̄(s̄ + span) - P̄(s̄)) / span [m/s]: the secant of the path ahead of s̄ [s] (world).

    The direction the tool must move in to be on the path when the command has acted: a joint
    velocity command is held for a control period and the servo follows it ~7 ms late, so the
    command of s̄_c moves the tool around s̄_c + span / 2 (``ControllerGains.travel_lookahead_s``).
    A secant, unlike the point tangent, does not alias a corner it spans. Clipped to the path's
    end (the last ``span_s`` of it); ``span_s`` <= 0: the point tangent P̄'(s̄).
    """
    if span_s <= 0.0:
        _, v = evaluator.sample_floats(scaled_arc_length)
        return np.array(v[3:6])
    hi = min(evaluator.duration_s, scaled_arc_length + span_s)
    lo = min(scaled_arc_length, max(0.0, hi - span_s))
    _, a = evaluator.sample_floats(lo)
    _, b = evaluator.sample_floats(hi)
    return (np.array(b[0:3]) - np.array(a[0:3])) / (hi - lo)


@dataclass(frozen=True, slots=True)
class ConvergingPathState:
    """The converging path at the tool: reference, DC and the local geometry of Q.

    With a reference filter (``converging_path_state(filter_half_width_s > 0)``) the path
    derivatives, and eq. 23 and Q'' built on them, are those of the averaged path P̃
    (``averaged_path_derivatives``); the reference point and DC are always P̄'s."""

    scaled_arc_length: float  # s̄_c [s]
    reference_world: np.ndarray  # p_d = P̄(s̄_c) [m]
    dc_world: np.ndarray  # DC = p_c - p_d [m] (eq. 21)
    dc_motion_world: np.ndarray  # DC without its component along ``normal_world`` [m]
    tangent_world: np.ndarray  # t = Q'(s̄_c) [m/s] (eq. 23)
    curvature_world: np.ndarray  # Q''(s̄_c) [m/s²]
    path_tangent_world: np.ndarray  # P̄'(s̄_c), or P̃'(s̄_c) when filtered [m/s]
    path_tangent_derivative_world: np.ndarray  # P̄''(s̄_c), or P̃''(s̄_c) when filtered [m/s²]
    travel_world: np.ndarray  # travel_chord + β_s DC_m [m/s]: the direction to move in


def converging_path_state(
    evaluator: PathEvaluator,
    p_world: np.ndarray,
    scaled_arc_length_hint: float,
    window_s: float,
    beta_s: float,
    normal_world: np.ndarray | None = None,
    *,
    filter_half_width_s: float = 0.0,
    travel_span_s: float = 0.0,
) -> ConvergingPathState:
    """Eqs. 20-23 at the tool, the controller's per-step call: ``project_onto_path`` (eq. 20),
    ``distance_vector`` (21), ``converging_path_tangent`` and ``converging_path_curvature`` (23).

    ``normal_world`` (unit, optional): the force-controlled direction (tool z). Its component of
    DC is removed before eqs. 22-23, the selection of eq. 34: the pressed tool sits f_d / k_pad
    below the planned surface, and the converging path must not steer against the force loop.
    ``filter_half_width_s`` [s]: eq. 23 and Q'' on the averaged path P̃
    (``averaged_path_derivatives``). ``travel_span_s`` [s]: ``travel_world`` is the secant
    ahead (``travel_chord``) plus eq. 23's compensation β_s DC_m. The defaults (0) are the
    paper's point values (then ``travel_world`` = ``tangent_world``).
    """
    s = project_onto_path(evaluator, p_world, scaled_arc_length_hint, window_s)
    s, v = evaluator.sample_floats(s)
    reference = np.array(v[0:3])
    dc = distance_vector(p_world, reference)
    dc_motion = dc if normal_world is None else dc - (dc @ normal_world) * normal_world
    point_tangent = np.array(v[3:6])
    if filter_half_width_s > 0.0:
        tangent, tangent_derivative = averaged_path_derivatives(evaluator, s, filter_half_width_s)
    else:
        tangent, tangent_derivative = point_tangent, np.array(v[6:9])
    chord = travel_chord(evaluator, s, travel_span_s) if travel_span_s > 0.0 else point_tangent
    return ConvergingPathState(
        scaled_arc_length=s,
        reference_world=reference,
        dc_world=dc,
        dc_motion_world=dc_motion,
        tangent_world=converging_path_tangent(tangent, dc_motion, beta_s),
        curvature_world=converging_path_curvature(tangent_derivative, dc_motion, beta_s),
        path_tangent_world=tangent,
        path_tangent_derivative_world=tangent_derivative,
        travel_world=converging_path_tangent(chord, dc_motion, beta_s),
    )


def _check_beta(beta_s: float) -> None:
    if not (isfinite(beta_s) and beta_s < 0.0):
        raise ValueError(f"beta_s must be a finite negative rate [1/s], got {beta_s}")


def _finite_vector(v: np.ndarray, name: str) -> np.ndarray:
    """``v`` as a float array, checked to be a finite 3-vector (plain floats: the controller
    calls this several times per step, and ``np.all(np.isfinite(.))`` has numpy's per-call
    overhead)."""
    a = np.asarray(v, dtype=float)
    if a.shape == (3,):
        x, y, z = a.tolist()
        if isfinite(x) and isfinite(y) and isfinite(z):
            return a
    raise ValueError(f"{name} must be a finite 3-vector, got {v!r}")
