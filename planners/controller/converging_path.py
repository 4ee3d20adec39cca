"""The converging path planner (docs/paper.md §5, eqs. 20-23), world frame, SI units.

s̄ = s / v_d is the scaled arc length [s] of ``ArcLengthPath``: a tool moving at v_d along P̄
advances s̄ at 1 s/s, so β_s is a rate in [1/s] and DC decays like exp(β_s t).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.cartesian_path import ArcLengthPath, PathProjection
from planners.controller.path_evaluator import PathEvaluator


def project_onto_path(
    path: ArcLengthPath,
    p_world: np.ndarray,
    scaled_arc_length_hint: float | None = None,
    window_s: float | None = None,
) -> PathProjection:
    """Reference p_d = P̄(s̄_c) for the tool position ``p_world`` [m] (eq. 20).

    With ``scaled_arc_length_hint`` (the s̄ already travelled [s]) only ``hint ± window_s`` is
    searched, which disambiguates paths that pass near themselves; without it, the whole path.
    """
    p = _finite_vector(p_world, "p_world")
    return path.project(p, scaled_arc_length_hint, window_s)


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
    """Eqs. 20-23 in one pass with the fast evaluator (the controller's per-step call).

    ``normal_world`` (unit, optional): the force-controlled direction (tool z). Its component of
    DC is removed before eqs. 22-23, the selection of eq. 34: the pressed tool sits f_d / k_pad
    below the planned surface, and the converging path must not steer against the force loop.
    """
    s = evaluator.project_local(p_world, scaled_arc_length_hint, window_s)
    s, v = evaluator.sample_floats(s)
    dc = np.array((p_world[0] - v[0], p_world[1] - v[1], p_world[2] - v[2]))
    dc_motion = dc if normal_world is None else dc - (dc @ normal_world) * normal_world
    tangent = np.array(v[3:6])
    tangent_derivative = np.array(v[6:9])
    return ConvergingPathState(
        scaled_arc_length=s,
        reference_world=np.array(v[0:3]),
        dc_world=dc,
        dc_motion_world=dc_motion,
        tangent_world=tangent + beta_s * dc_motion,
        curvature_world=tangent_derivative + (beta_s * beta_s) * dc_motion,
        path_tangent_world=tangent,
        path_tangent_derivative_world=tangent_derivative,
    )


def _check_beta(beta_s: float) -> None:
    if not (np.isfinite(beta_s) and beta_s < 0.0):
        raise ValueError(f"beta_s must be a finite negative rate [1/s], got {beta_s}")


def _finite_vector(v: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 3-vector, got {v!r}")
    return a
