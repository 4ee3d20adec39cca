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


@dataclass(frozen=True, slots=True)
class ConvergingPathState:
    """The converging path at the tool: reference, DC and the local geometry of Q."""

    scaled_arc_length: float  # s̄_c [s]
    reference_world: np.ndarray  # p_d = P̄(s̄_c) [m]
    dc_world: np.ndarray  # DC = p_c - p_d [m] (eq. 21)
    dc_motion_world: np.ndarray  # DC without its component along ``normal_world`` [m]
    tangent_world: np.ndarray  # t = Q'(s̄_c) [m/s] (eq. 23)
    curvature_world: np.ndarray  # Q''(s̄_c) [m/s²]
    path_tangent_world: np.ndarray  # P̄'(s̄_c) [m/s]
    path_tangent_derivative_world: np.ndarray  # P̄''(s̄_c) [m/s²]


def converging_path_state(
    evaluator: PathEvaluator,
    p_world: np.ndarray,
    scaled_arc_length_hint: float,
    window_s: float,
    beta_s: float,
    normal_world: np.ndarray | None = None,
) -> ConvergingPathState:
    """Eqs. 20-23 at the tool, the controller's per-step call: ``project_onto_path`` (eq. 20),
    ``distance_vector`` (21), ``converging_path_tangent`` and ``converging_path_curvature`` (23).

    ``normal_world`` (unit, optional): the force-controlled direction (tool z). Its component of
    DC is removed before eqs. 22-23, the selection of eq. 34: the pressed tool sits f_d / k_pad
    below the planned surface, and the converging path must not steer against the force loop.
    """
    s = project_onto_path(evaluator, p_world, scaled_arc_length_hint, window_s)
    s, v = evaluator.sample_floats(s)
    reference = np.array(v[0:3])
    dc = distance_vector(p_world, reference)
    dc_motion = dc if normal_world is None else dc - (dc @ normal_world) * normal_world
    tangent = np.array(v[3:6])
    tangent_derivative = np.array(v[6:9])
    return ConvergingPathState(
        scaled_arc_length=s,
        reference_world=reference,
        dc_world=dc,
        dc_motion_world=dc_motion,
        tangent_world=converging_path_tangent(tangent, dc_motion, beta_s),
        curvature_world=converging_path_curvature(tangent_derivative, dc_motion, beta_s),
        path_tangent_world=tangent,
        path_tangent_derivative_world=tangent_derivative,
    )


def _check_beta(beta_s: float) -> None:
    if not (isfinite(beta_s) and beta_s < 0.0):
        raise ValueError(f"beta_s must be a finite negative rate [1/s], got {beta_s}")


def _finite_vector(v: np.ndarray, name: str) -> np.ndarray:
    """``v`` as a float array, checked to be a finite 3-vector (plain floats: the controller
    calls this several times per step, and ``np.all(np.isfinite(.))`` costs ~8 µs)."""
    a = np.asarray(v, dtype=float)
    if a.shape == (3,):
        x, y, z = a.tolist()
        if isfinite(x) and isfinite(y) and isfinite(z):
            return a
    raise ValueError(f"{name} must be a finite 3-vector, got {v!r}")
