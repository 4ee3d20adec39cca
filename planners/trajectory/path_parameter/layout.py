"""Where each block of variables sits in the NLP vector of ``plan_path_parameter``.

Interior (constant-speed stages 1 … N−2): K knots in the arc length s [m], each with the joint
position q [rad] and its derivatives in τ = s / v_ref [s] (v_ref the initial guess's speed:
a unit that keeps them O(1)), q_τ = q' v_ref [rad/s] and q_ττ = q'' v_ref² [rad/s²] (a cubic
spline: rows tie q_ττ to the cubic Hermite polynomial of (q, q_τ) on each interval, which
makes it C²). Ramps (stage 0 and N−1), each from its rest end: the joint path Q(σ), a Bézier
curve of degree d in the ramp parameter σ ∈ [0, 1] (σ = 0 at rest, 1 at the junction) with
its d + 1 control points, and the time law σ(t) in the ramp's own time from rest, a C²
quintic spline on n_r equal intervals (σ, σ̇, σ̈ at its n_r + 1 grid points, one Δt scaled
by ``DT_REF_S``). Last: u = v_ref / v_d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DT_REF_S = 0.01  # ramp Δt variables are Δt / DT_REF_S


@dataclass(frozen=True)
class Layout:
    """Variable indices. ``knot_q``/``knot_qs``/``knot_qss``: (n, K) q, q_τ, q_ττ (τ = s /
    v_ref); ``ramp_control``: per ramp (n, d + 1) control points of Q(σ) (column 0 at rest);
    ``ramp_grid``: per ramp (3, n_r + 1) rows σ, σ̇, σ̈ (column 0 at rest, in the ramp's own
    time); ``ramp_dt``: (2,); ``u``: the index of u = v_ref / v_d."""

    n_joints: int
    knot_s: np.ndarray  # (K,) arc length of the knots [m]
    knot_stage: np.ndarray  # (K-1,) interior stage of each knot interval (0 = stage 1)
    waypoint_knot: np.ndarray  # (N-1,) knot index of waypoints 1 … N-1
    knot_q: np.ndarray
    knot_qs: np.ndarray
    knot_qss: np.ndarray
    ramp_control: tuple[np.ndarray, np.ndarray]
    ramp_grid: tuple[np.ndarray, np.ndarray]
    ramp_dt: np.ndarray
    u: int
    n_variables: int

    @property
    def n_knots(self) -> int:
        return int(self.knot_s.size)

    @property
    def knot_h(self) -> np.ndarray:
        """(K-1,) knot interval lengths [m]."""
        return np.diff(self.knot_s)


def make_layout(n_joints: int, waypoint_s: np.ndarray, intervals: int,
                ramp_intervals: int, ramp_degree: int) -> Layout:
    """The layout for waypoints at arc lengths ``waypoint_s`` (N+1,) [m], ``intervals`` knot
    intervals per interior stage, ``ramp_intervals`` time intervals and a Bézier path of
    degree ``ramp_degree`` per ramp."""
    n_int = waypoint_s.size - 3  # interior stages
    frac = np.arange(intervals) / intervals
    knot_s = np.concatenate([(waypoint_s[1:-2, None] + np.diff(waypoint_s)[1:-1, None]
                              * frac[None, :]).ravel(), waypoint_s[-2:-1]])
    knots = np.arange(knot_s.size * 3 * n_joints).reshape(knot_s.size, 3 * n_joints).T
    start = knots.size
    grids, controls = [], []
    for _ in range(2):
        size = n_joints * (ramp_degree + 1)
        controls.append(np.arange(start, start + size).reshape(ramp_degree + 1, n_joints).T)
        start += size
        grids.append(np.arange(start, start + 3 * (ramp_intervals + 1)).reshape(-1, 3).T)
        start += 3 * (ramp_intervals + 1)
    return Layout(n_joints, knot_s, np.repeat(np.arange(n_int), intervals),
                  np.arange(n_int + 1) * intervals, knots[:n_joints], knots[n_joints:2 * n_joints],
                  knots[2 * n_joints:], (controls[0], controls[1]),
                  (grids[0], grids[1]), np.array([start, start + 1]), start + 2, start + 3)
