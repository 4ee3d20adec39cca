"""Where each block of variables sits in the NLP vector of ``plan_path_parameter``.

Interior (constant-speed stages 1 … N−2): K knots in the arc length s [m], each with the joint
position q [rad] and its derivatives in τ = s / v_ref [s] (v_ref the initial guess's speed:
a unit that keeps them O(1)), q_τ = q' v_ref [rad/s] and q_ττ = q'' v_ref² [rad/s²] (a cubic
spline: rows tie q_ττ to the cubic Hermite polynomial of (q, q_τ) on each interval, which
makes it C²). Ramps (stage 0 and N−1): Hermite–Simpson grids in time with z = (q, q̇, q̈) at
their n_r + 1 grid points and n_r midpoints, and one Δt each (scaled by ``DT_REF_S``). Last:
u = v_ref / v_d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DT_REF_S = 0.01  # ramp Δt variables are Δt / DT_REF_S


@dataclass(frozen=True)
class Layout:
    """Variable indices. ``knot_q``/``knot_qs``/``knot_qss``: (n, K) q, q_τ, q_ττ (τ = s /
    v_ref); ``ramp_grid``/``ramp_mid``: per ramp (3n, n_r + 1) / (3n, n_r) rows q, q̇, q̈;
    ``ramp_dt``: (2,); ``u``: the index of u = v_ref / v_d."""

    n_joints: int
    knot_s: np.ndarray  # (K,) arc length of the knots [m]
    knot_stage: np.ndarray  # (K-1,) interior stage of each knot interval (0 = stage 1)
    waypoint_knot: np.ndarray  # (N-1,) knot index of waypoints 1 … N-1
    knot_q: np.ndarray
    knot_qs: np.ndarray
    knot_qss: np.ndarray
    ramp_grid: tuple[np.ndarray, np.ndarray]
    ramp_mid: tuple[np.ndarray, np.ndarray]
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
                ramp_intervals: int) -> Layout:
    """The layout for waypoints at arc lengths ``waypoint_s`` (N+1,) [m], ``intervals`` knot
    intervals per interior stage and ``ramp_intervals`` per ramp."""
    n_int = waypoint_s.size - 3  # interior stages
    frac = np.arange(intervals) / intervals
    knot_s = np.concatenate([(waypoint_s[1:-2, None] + np.diff(waypoint_s)[1:-1, None]
                              * frac[None, :]).ravel(), waypoint_s[-2:-1]])
    start = 0
    knots = np.arange(knot_s.size * 3 * n_joints).reshape(knot_s.size, 3 * n_joints).T
    start = knots.size
    grids, mids = [], []
    for _ in range(2):
        m = 3 * n_joints
        grids.append(np.arange(start, start + m * (ramp_intervals + 1)).reshape(-1, m).T)
        start += m * (ramp_intervals + 1)
        mids.append(np.arange(start, start + m * ramp_intervals).reshape(-1, m).T)
        start += m * ramp_intervals
    return Layout(n_joints, knot_s, np.repeat(np.arange(n_int), intervals),
                  np.arange(n_int + 1) * intervals, knots[:n_joints], knots[n_joints:2 * n_joints],
                  knots[2 * n_joints:],
                  (grids[0], grids[1]), (mids[0], mids[1]), np.array([start, start + 1]),
                  start + 2, start + 3)
