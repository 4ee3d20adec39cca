"""The ramp stages of ``plan_path_parameter`` (first and last stage: rest ↔ v_d) as a joint path
and a time law on it.

Each ramp is written from its rest end (the last stage mirrored in time: the same rows hold,
the rigid-body torque is even in q̇):

- **path**: Q(σ), a Bézier curve of degree d in the ramp parameter σ ∈ [0, 1] (σ = 0 at
  rest, 1 at the junction with the interior), its control points P_0 … P_d variables. P_0 and
  P_d are the waypoints; P_{d−1} and P_{d−2} follow from the interior's q' and q'' at the
  junction (Q'(1) = ± l q', Q''(1) = l² q'', l the stage length: the whole program's joint
  path is C² there). The tube and the curvature bound are rows of the path alone, at fixed σ:
  κ = ‖p_σ × p_σσ‖ / ‖p_σ‖³ with p_σ = J_v Q', p_σσ = J_v Q'' + J̇_v Q' does not depend on
  the time law, and is defined where the tool is at rest too (a time-domain row divides by
  the speed there);
- **time law**: σ(t) from rest, a quintic spline on n_r equal intervals of one Δt (σ, σ̇, σ̈
  at its grid points; each interval the quintic Hermite polynomial of its ends, so σ(t) is C²
  by construction and needs no defect rows), σ̇ ≥ 0 (the tool never goes back), rest at
  t = 0 (σ = σ̇ = σ̈ = 0: q̇ = q̈ = 0), and at the junction σ = 1, σ̈ = 0, σ̇ = v_d / l (the
  interior's q̇ = q' v_d and q̈ = q'' v_d²). With q̇ = Q' σ̇ and q̈ = Q' σ̈ + Q'' σ̇², the
  rows of eq. 10 (|q̇|, |q̈|, |τ| ≤ their bounds) and the speed ≤ v_d hold at the grid
  points and at ``LAW_SAMPLES`` inside every interval: they hold on the trajectory itself,
  q(t) = Q(σ(t)), not on an interpolant of it.
"""

from __future__ import annotations

from math import comb

import casadi as ca
import numpy as np

from planners.trajectory.dynamics import CasadiDynamics
from planners.trajectory.nlp_blocks import ConstraintBlock
from planners.trajectory.path_parameter.blocks import TUBE_PARAMS, make_block, tube_expr
from planners.trajectory.path_parameter.layout import DT_REF_S

LAW_SAMPLES = (1 / 6, 1 / 3, 0.5, 2 / 3, 5 / 6)  # rows inside each time-law interval (τ / Δt)


def bezier(control, sigma):
    """Q, Q' = dQ/dσ and Q'' of the Bézier curve with control points ``control`` (n, d + 1)
    at ``sigma``: a NumPy array (P,) (returns (n, P) arrays) or a CasADi scalar (returns
    (n, 1) expressions)."""
    d = control.shape[1] - 1
    first = control[:, 1:] - control[:, :-1]
    second = first[:, 1:] - first[:, :-1]
    return (_combine(control, sigma), d * _combine(first, sigma),
            d * (d - 1) * _combine(second, sigma))


def _combine(points, sigma):
    """Σ_i B_{i,k}(σ) points_i, B the Bernstein polynomials of degree k = columns − 1."""
    k = points.shape[1] - 1
    basis = [comb(k, i) * sigma**i * (1.0 - sigma) ** (k - i) for i in range(k + 1)]
    if isinstance(points, np.ndarray):
        return points @ np.vstack([np.broadcast_to(b, np.shape(sigma)) for b in basis])
    return ca.mtimes(points, ca.vertcat(*basis))


def time_law(z0, z1, h, frac):
    """σ, σ̇, σ̈ at τ = ``frac`` h of the quintic Hermite polynomial with z = (σ, σ̇, σ̈) =
    ``z0`` at τ = 0 and ``z1`` at τ = h. Arithmetic only (NumPy or CasADi)."""
    a0, b0, c0 = z0[0], z0[1] * h, z0[2] * h**2  # in the unit interval T = τ / h
    a1, b1, c1 = z1[0], z1[1] * h, z1[2] * h**2
    e3 = 10.0 * (a1 - a0) - 6.0 * b0 - 4.0 * b1 - 1.5 * c0 + 0.5 * c1
    e4 = -15.0 * (a1 - a0) + 8.0 * b0 + 7.0 * b1 + 1.5 * c0 - c1
    e5 = 6.0 * (a1 - a0) - 3.0 * b0 - 3.0 * b1 - 0.5 * c0 + 0.5 * c1
    t = frac
    sigma = a0 + t * (b0 + t * (0.5 * c0 + t * (e3 + t * (e4 + t * e5))))
    sigma_t = b0 + t * (c0 + t * (3.0 * e3 + t * (4.0 * e4 + t * 5.0 * e5)))
    sigma_tt = c0 + t * (6.0 * e3 + t * (12.0 * e4 + t * 20.0 * e5))
    return sigma, sigma_t / h, sigma_tt / h**2


def joint_motion(control, sigma, sigma_dot, sigma_ddot):
    """q, q̇ = Q' σ̇ and q̈ = Q' σ̈ + Q'' σ̇² of a ramp (its own time, from rest)."""
    q, dq, ddq = bezier(control, sigma)
    return q, dq * sigma_dot, dq * sigma_ddot + ddq * sigma_dot**2


def geometry_sigma(samples: int) -> np.ndarray:
    """(samples,) the fixed σ of each ramp's tube and curvature rows: interval midpoints of a
    uniform grid (the ends are the waypoint and the junction knot, whose rows are the
    interior's)."""
    return (np.arange(samples) + 0.5) / samples


def ramp_blocks(dyn: CasadiDynamics, layout, tube_par: tuple[np.ndarray, np.ndarray],
                kappa: tuple[float, float], stage_lengths_m: tuple[float, float],
                tau_limit: np.ndarray, effort: np.ndarray, acceleration_limits: np.ndarray,
                velocity_limits: np.ndarray, v_ref: float) -> list[ConstraintBlock]:
    """The blocks of both ramps. ``tube_par``: per ramp (16, G) at ``geometry_sigma(G)``;
    ``kappa``: κ_max [1/m] per ramp (inf: no curvature rows); ``stage_lengths_m``: l of the
    first and last stage [m]; ``v_ref``: the unit speed of τ [m/s]."""
    blocks = _motion_blocks(dyn, layout, tau_limit, effort, acceleration_limits,
                             velocity_limits, v_ref)
    blocks += _geometry_blocks(dyn, layout, tube_par, kappa, stage_lengths_m)
    blocks += _junction_blocks(layout, stage_lengths_m, v_ref)
    return blocks


def _controls(layout, ramp: int, items: int) -> np.ndarray:
    """(n (d + 1), items) ramp ``ramp``'s control point indices, column-major, repeated."""
    return np.repeat(layout.ramp_control[ramp].T.ravel()[:, None], items, axis=1)


def _interval_columns(layout, items: tuple[np.ndarray, np.ndarray], with_u: bool) -> np.ndarray:
    """Locals z_k, z_{k+1}, Δt, control points (and u) of the intervals ``items`` (per ramp)."""
    cols = []
    for r in range(2):
        grid, k = layout.ramp_grid[r], items[r]
        block = [grid[:, k], grid[:, k + 1], np.full((1, k.size), layout.ramp_dt[r]),
                 _controls(layout, r, k.size)]
        if with_u:
            block.append(np.full((1, k.size), layout.u))
        cols.append(np.vstack(block))
    return np.hstack(cols)


def _motion_rows(dyn: CasadiDynamics, control, law, u, inv_v2, limits, torque: bool):
    """At one point of the motion, law = (σ, σ̇, σ̈): q̇ / q̇_max, q̈ / q̈_max (bounds ±1),
    ‖J_v q̇‖² u² / v_ref² − 1 (≤ 0: speed ≤ v_d) and, with ``torque``, τ / effort."""
    velocity_limits, acceleration_limits, effort = limits
    q, qd, qdd = joint_motion(control, *law)
    rows = [qd / velocity_limits, qdd / acceleration_limits,
            ca.sumsqr(dyn.tcp(q, qd)[2]) * u**2 * inv_v2 - 1.0]
    if torque:
        rows.append(dyn.rnea(q, qd, qdd) / effort)
    return ca.vertcat(*rows)


def _motion_bounds(n: int, torque_limit: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``_motion_rows`` (``torque_limit``: τ_max / effort, ``None``: no torque)."""
    low, high = np.r_[-np.ones(2 * n), -np.inf], np.r_[np.ones(2 * n), 0.0]
    if torque_limit is not None:
        low, high = np.r_[low, -torque_limit], np.r_[high, torque_limit]
    return low, high


def _motion_blocks(dyn: CasadiDynamics, layout, tau_limit: np.ndarray, effort: np.ndarray,
                   acceleration_limits: np.ndarray, velocity_limits: np.ndarray,
                   v_ref: float) -> list[ConstraintBlock]:
    """The rows of ``_motion_rows`` at the time law's grid points, but the rest point (all
    zero there) and the junction (the interior's rows hold there; only its torque, which the
    interior has no row of, is kept), and at ``LAW_SAMPLES`` inside every interval, the
    torque at the midpoint only (it does not bind on these ramps; ``dense_checks`` checks it
    between)."""
    n, d1 = layout.n_joints, layout.ramp_control[0].shape[1]
    limits = (velocity_limits, acceleration_limits, effort)
    lim = tau_limit / effort
    par = ca.SX.sym("par", 1)  # 1 / v_ref² (a parameter: one compiled block for any v_ref)
    inv_v2 = np.full((1, 1), 1.0 / v_ref**2)
    loc = ca.SX.sym("l", 7 + n * d1 + 1)  # z_k, z_{k+1}, Δt, control points, u
    control = ca.reshape(loc[7:7 + n * d1], n, d1)
    rows, low, high = [], [], []
    for f in LAW_SAMPLES:
        law = time_law(loc[0:3], loc[3:6], DT_REF_S * loc[6], f)
        rows.append(_motion_rows(dyn, control, law, loc[-1], par[0], limits, f == 0.5))
        bounds = _motion_bounds(n, lim if f == 0.5 else None)
        low.append(bounds[0])
        high.append(bounds[1])
    k = np.arange(layout.ramp_grid[0].shape[1] - 1)
    blocks = [make_block("ramp joint speed, acceleration, tool speed <= v_d, torque "
                         "(inside the time-law intervals)", "pp_ramp_interval", [loc, par],
                         ca.vertcat(*rows), _interval_columns(layout, (k, k), True), inv_v2,
                         np.concatenate(low)[:, None], np.concatenate(high)[:, None])]
    loc = ca.SX.sym("l", 3 + n * d1 + 1)  # at a grid point: z, control points, u
    rows = _motion_rows(dyn, ca.reshape(loc[3:3 + n * d1], n, d1), (loc[0], loc[1], loc[2]),
                        loc[-1], par[0], limits, True)
    low, high = _motion_bounds(n, lim)
    cols, junction = [], []
    for r in range(2):
        points = layout.ramp_grid[r][:, 1:-1]
        cols.append(np.vstack([points, _controls(layout, r, points.shape[1]),
                               np.full((1, points.shape[1]), layout.u)]))
        junction.append(np.concatenate([layout.ramp_grid[r][:, -1], _controls(layout, r, 1)[:, 0]]))
    blocks.append(make_block("ramp joint speed, acceleration, tool speed <= v_d, torque "
                             "(grid points)", "pp_ramp_node", [loc, par], rows, np.hstack(cols),
                             inv_v2, low[:, None], high[:, None]))
    loc = ca.SX.sym("l", 3 + n * d1)
    q, qd, qdd = joint_motion(ca.reshape(loc[3:], n, d1), loc[0], loc[1], loc[2])
    blocks.append(make_block("ramp torque at the junction", "pp_ramp_junction_torque",
                             [loc, ca.SX.sym("par", 0)], dyn.rnea(q, qd, qdd) / effort,
                             np.stack(junction, axis=1), np.zeros((0, 1)), -lim[:, None],
                             lim[:, None]))
    return blocks


def _geometry_blocks(dyn: CasadiDynamics, layout, tube_par: tuple[np.ndarray, np.ndarray],
                     kappa: tuple[float, float],
                     stage_lengths_m: tuple[float, float]) -> list[ConstraintBlock]:
    """Tube (≤ 1) and, with a finite κ_max, curvature rows (‖p_σ × p_σσ‖² ≤ κ_max² ‖p_σ‖⁶,
    scaled by 1 / (κ_max² l⁶): ‖p_σ‖ is about the stage length l) of the ramp paths at
    ``geometry_sigma``."""
    n = layout.n_joints
    curvature = bool(np.all(np.isfinite(kappa)))
    d1 = layout.ramp_control[0].shape[1]
    z, par = ca.SX.sym("z", n * d1), ca.SX.sym("par", TUBE_PARAMS + 3)  # tube, κ², 1/(κ² l⁶), σ
    q, dq, ddq = bezier(ca.reshape(z, n, d1), par[-1])
    p, _, p_s = dyn.tcp(q, dq)
    rows = [tube_expr(p, par[:TUBE_PARAMS])]
    if curvature:
        p_ss = dyn.tcp_acceleration(q, dq, ddq)
        rows.append((ca.sumsqr(ca.cross(p_s, p_ss)) - par[TUBE_PARAMS] * ca.sumsqr(p_s) ** 3)
                    * par[TUBE_PARAMS + 1])
    params = []
    for r in range(2):
        g = tube_par[r].shape[1]
        k = kappa[r] if curvature else 1.0
        params.append(np.vstack([tube_par[r], np.full((1, g), k**2),
                                 np.full((1, g), 1.0 / (k**2 * stage_lengths_m[r] ** 6)),
                                 geometry_sigma(g)[None, :]]))
    return [make_block("ramp path tolerance and curvature (in sigma)", "pp_ramp_geometry"
                       + ("_kappa" if curvature else ""), [z, par], ca.vertcat(*rows),
                       np.hstack([_controls(layout, r, tube_par[r].shape[1]) for r in range(2)]),
                       np.hstack(params),
                       np.r_[-np.inf, -np.inf][:len(rows), None],
                       np.r_[1.0, 0.0][:len(rows), None])]


def _junction_blocks(layout, stage_lengths_m: tuple[float, float],
                     v_ref: float) -> list[ConstraintBlock]:
    """Ramp ↔ interior at waypoints 1 and N−1: Q'(1) = ± l q', Q''(1) = l² q'' (q' = q_τ /
    v_ref, q'' = q_ττ / v_ref²; + on the first ramp, − on the last, whose σ runs against s)
    and σ̇ = v_d / l at σ = 1 (σ̇ u l / v_ref = 1)."""
    n, d = layout.n_joints, layout.ramp_control[0].shape[1] - 1
    loc, par = ca.SX.sym("l", 5 * n), ca.SX.sym("par", 1)  # P_{d-2}, P_{d-1}, P_d, q_τ, q_ττ
    p2, p1, p0, qs, qss = ca.vertsplit(loc, list(range(0, 5 * n + 1, n)))
    scale = par[0]  # ± l / v_ref
    rows = ca.vertcat(d * (p0 - p1) - scale * qs,
                      d * (d - 1) * (p0 - 2.0 * p1 + p2) - scale**2 * qss)
    cols, params = [], []
    for r, knot in ((0, 0), (1, -1)):
        c = layout.ramp_control[r]
        cols.append(np.concatenate([c[:, -3], c[:, -2], c[:, -1], layout.knot_qs[:, knot],
                                    layout.knot_qss[:, knot]]))
        params.append([(1.0 if r == 0 else -1.0) * stage_lengths_m[r] / v_ref])
    blocks = [make_block("junction ramp path / interior (Q' = +-l q', Q'' = l^2 q'')",
                         "pp_ramp_junction_path", [loc, par], rows, np.stack(cols, axis=1),
                         np.array(params).T, 0.0, 0.0)]
    loc, par = ca.SX.sym("l", 2), ca.SX.sym("par", 1)  # σ̇ at the junction, u; l / v_ref
    cols = np.array([[layout.ramp_grid[r][1, -1], layout.u] for r in range(2)]).T
    blocks.append(make_block("junction ramp time law (sigma_dot = v_d / l)",
                             "pp_ramp_junction_law", [loc, par], loc[0] * loc[1] * par[0] - 1.0,
                             cols, np.array([[stage_lengths_m[0], stage_lengths_m[1]]]) / v_ref,
                             0.0, 0.0))
    return blocks
