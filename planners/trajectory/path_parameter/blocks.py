"""Constraint blocks of the path-parameter NLP (``planners.trajectory.nlp_blocks`` blocks, exact
derivatives per block).

Interior, in the arc length s [m] of the tool, variables in τ = s / v_ref (v_d constant, so
t = s / v_d + const): q̇ = q_τ / u, q̈ = q_ττ / u² with u = v_ref / v_d (below, q' stands for
q_τ and q'' for q_ττ, w for u). Between knots q(s) is the cubic
Hermite polynomial of (q, q') at its two knots (q'' linear in s):

- C² continuity: q'' from the left = q'' from the right at every inner knot (linear rows);
- constant speed (eq. 5 in s): ‖J_v(q) q'‖² = 1 at the knots, within ±0.5 % at interval
  midpoints;
- acceleration (eq. 10): |q''_j| ≤ q̈_max,j w² at both ends of every interval (q'' is linear,
  so this holds on the whole interval);
- velocity: |q'_j| ≤ q̇_max,j w at the knots;
- path tolerance and curvature at knots and midpoints (curvature κ = ‖p' × p''‖ / ‖p'‖³
  with p' = J_v q', p'' = J_v q'' + J̇_v q' in s).

Ramps (first and last stage) are the time-domain Hermite–Simpson stages of
``plan_time_optimal`` (eq. 3 defects, torque, speed ≤ v_d, tube, q̈ between knots,
curvature); the junction rows tie a ramp's end node to the interior's end knot:
q̇ w = q', q̈ w² = q''.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planners.trajectory import hermite_simpson_cubic
from planners.trajectory.collocation import acceleration_between_knots
from planners.trajectory.dynamics import CasadiDynamics
from planners.trajectory.nlp_blocks import ConstraintBlock
from planners.trajectory.path_parameter.layout import DT_REF_S

_VELOCITY_SAMPLES = (0.0, 0.25, 0.5, 0.75)  # interior |q'| rows in each interval (τ / h)
_TUBE_SAMPLES = (0.25, 0.75)  # ramp tube rows between a grid point and the midpoint (τ / h)
# the speed at interval midpoints within ±SPEED_BAND of v_d (an equality there would be
# nearly implied by the knots' on short intervals: a near-singular Jacobian)
SPEED_BAND = 0.005
TUBE_PARAMS = 16  # σ_0, curve piece (3, 4) in σ, σ range (2), 1 / tol²


def make_block(name: str, fid: str, inputs: list, expr: ca.SX, var_index: np.ndarray,
               params: np.ndarray, lower, upper) -> ConstraintBlock:
    """A ``ConstraintBlock`` of ``expr`` over the columns of ``var_index``; bounds broadcast."""
    items = var_index.shape[1]
    m = expr.numel()
    params = np.asarray(params, dtype=float)
    params = np.broadcast_to(params, (params.shape[0], items)) if params.shape[1] == 1 \
        else params
    return ConstraintBlock(name, ca.Function(fid, inputs, [expr]),
                           np.asarray(var_index, dtype=int), np.ascontiguousarray(params),
                           np.broadcast_to(np.asarray(lower, dtype=float), (m, items)),
                           np.broadcast_to(np.asarray(upper, dtype=float), (m, items)))


def hermite(q0, d0, q1, d1, h):
    """Cubic Hermite polynomial on [0, h] from (q, q') at both ends: q''(0), q''(h), and q, q',
    q'' at h / 2. Arithmetic only (NumPy arrays or CasADi expressions)."""
    delta = (q1 - q0) / h
    c2 = (3.0 * delta - 2.0 * d0 - d1) / h
    c3 = (-2.0 * delta + d0 + d1) / h**2
    a0, a1 = 2.0 * c2, 2.0 * c2 + 6.0 * c3 * h
    return (a0, a1, 0.5 * (q0 + q1) + h * (d0 - d1) / 8.0,
            1.5 * delta - 0.25 * (d0 + d1), 0.5 * (a0 + a1))


def tube_expr(p: ca.SX, par: ca.SX) -> ca.SX:
    """‖p − c(σ̂)‖² / tol² with σ̂ one Gauss–Newton foot-point step from σ_0 on the stage's
    curve piece c(σ) (cubic in σ ∈ [0, 1]), clamped to the σ range: conservative, any curve
    point is at least as far as the foot point."""
    sig0, coef, sig_range = par[0], ca.reshape(par[1:13], 3, 4), par[13:15]

    def curve_at(sig):
        return coef[:, 0] + sig * (coef[:, 1] + sig * (coef[:, 2] + sig * coef[:, 3]))

    dc0 = coef[:, 1] + sig0 * (2.0 * coef[:, 2] + 3.0 * sig0 * coef[:, 3])
    sig = sig0 + ca.dot(p - curve_at(sig0), dc0) / ca.sumsqr(dc0)
    sig = ca.fmin(ca.fmax(sig, sig_range[0]), sig_range[1])
    return ca.sumsqr(p - curve_at(sig)) * par[15]


def _point_rows(dyn: CasadiDynamics, q, qs, qss, tube_par, kappa_sq, inv_v2, curvature: bool):
    """Interior rows at one point, derivatives in τ = s / v_ref (``inv_v2`` = 1 / v_ref²):
    ‖J_v q_τ‖² / v_ref² − 1 (= 0), tube (≤ 1), curvature (≤ 0; κ does not depend on the
    parametrization)."""
    p, _, ps = dyn.tcp(q, qs)
    rows = [ca.sumsqr(ps) * inv_v2 - 1.0, tube_expr(p, tube_par)]
    if curvature:
        pss = dyn.tcp_acceleration(q, qs, qss)
        rows.append((ca.sumsqr(ca.cross(ps, pss)) - kappa_sq * ca.sumsqr(ps) ** 3)
                    * inv_v2**3 / kappa_sq)
    return rows


def interior_blocks(dyn: CasadiDynamics, layout, tube_par: tuple[np.ndarray, np.ndarray],
                    kappa_sq: np.ndarray, acceleration_limits: np.ndarray,
                    velocity_limits: np.ndarray, v_ref: float,
                    free: tuple[np.ndarray, np.ndarray] | None = None) -> list[ConstraintBlock]:
    """The interior's blocks, in τ = s / ``v_ref`` [s] (knot variables q, q_τ = q' v_ref,
    q_ττ = q'' v_ref²: the units of q̇ and q̈). ``tube_par``: (16, K) at knots, (16, K-1) at
    midpoints; ``kappa_sq``: (K-1,) κ_max² per interval [1/m²] (inf: no curvature rows).
    ``free``: the indices of the knots (K,) and knot intervals (K-1,) that get rows (the
    others belong to a held part of the path, whose variables are bounded to their values);
    ``None``: all."""
    if free is None:
        free = (np.arange(layout.n_knots), np.arange(layout.n_knots - 1))
    knot_free, interval_free = free
    n = layout.n_joints
    curvature = bool(np.all(np.isfinite(kappa_sq)))
    kap = np.where(np.isfinite(kappa_sq), kappa_sq, 1.0)
    per_point = 3 if curvature else 2
    low, high = np.r_[0.0, -np.inf, -np.inf][:per_point], np.r_[0.0, 1.0, 0.0][:per_point]
    z, par = ca.SX.sym("z", 3 * n), ca.SX.sym("par", TUBE_PARAMS + 2)  # tube, κ², 1 / v_ref²
    rows = _point_rows(dyn, z[:n], z[n:2 * n], z[2 * n:], par[:TUBE_PARAMS], par[TUBE_PARAMS],
                       par[TUBE_PARAMS + 1], curvature)
    inv_v2 = np.full((1, layout.n_knots), 1.0 / v_ref**2)
    h = layout.knot_h / v_ref  # [s]
    knot_kappa = np.concatenate([kap, kap[-1:]])
    knot_kappa[1:-1] = np.minimum(kap[:-1], kap[1:])
    knots = np.vstack([layout.knot_q, layout.knot_qs, layout.knot_qss])
    blocks = [make_block("interior speed, tube, curvature at knots", "pp_knot", [z, par],
                         ca.vertcat(*rows), knots[:, knot_free],
                         np.vstack([tube_par[0], knot_kappa, inv_v2])[:, knot_free],
                         low[:, None], high[:, None])]
    loc, par = ca.SX.sym("l", 6 * n), ca.SX.sym("par", TUBE_PARAMS + 3)  # h, tube, κ², 1 / v²
    q0, d0, a0, q1, d1, a1 = ca.vertsplit(loc, list(range(0, 6 * n + 1, n)))
    qm, dm, am = _midpoint(q0, d0, a0, q1, d1, a1, par[0])
    rows = _point_rows(dyn, qm, dm, am, par[1:1 + TUBE_PARAMS], par[1 + TUBE_PARAMS],
                       par[2 + TUBE_PARAMS], curvature)
    var = np.vstack([knots[:, :-1], knots[:, 1:]])
    params = np.vstack([h[None, :], tube_par[1], kap[None, :], inv_v2[:, 1:]])
    band = np.r_[(1.0 - SPEED_BAND) ** 2 - 1.0, (1.0 + SPEED_BAND) ** 2 - 1.0]
    blocks.append(make_block("interior speed band, tube, curvature at midpoints", "pp_mid",
                             [loc, par], ca.vertcat(*rows), var[:, interval_free],
                             params[:, interval_free],
                             np.r_[band[0], low[1:]][:, None],
                             np.r_[band[1], high[1:]][:, None]))
    return blocks + _interior_limit_blocks(layout, h, acceleration_limits, velocity_limits,
                                           knot_free, interval_free)


def _midpoint(q0, d0, a0, q1, d1, a1, h):
    """q, q', q'' at h / 2 of the cubic with (q, q', q'') at both ends (its third derivative
    is (a1 − a0) / h)."""
    return (0.5 * (q0 + q1) + h * (d0 - d1) / 8.0, 0.5 * (d0 + d1) - h * (a1 - a0) / 8.0,
            0.5 * (a0 + a1))


def _interior_limit_blocks(layout, h: np.ndarray, acceleration_limits: np.ndarray,
                           velocity_limits: np.ndarray, knot_free: np.ndarray,
                           interval_free: np.ndarray) -> list[ConstraintBlock]:
    """Cubic consistency rows (knot intervals ``h`` in τ [s]), |q_ττ| ≤ q̈_max u² (eq. 10 in
    s) and |q_τ| ≤ q̇_max u, u = v_ref / v_d, on the knots ``knot_free`` and intervals
    ``interval_free``."""
    n = layout.n_joints
    knots = np.vstack([layout.knot_q, layout.knot_qs, layout.knot_qss])
    loc, par = ca.SX.sym("l", 6 * n), ca.SX.sym("par", 1)
    q0, d0, a0, q1, d1, a1 = ca.vertsplit(loc, list(range(0, 6 * n + 1, n)))
    h0, h1 = hermite(q0, d0, q1, d1, par[0])[:2]
    blocks = [make_block("interior cubic spline (q'' = Hermite q'' at both ends, x h)",
                         "pp_spline", [loc, par], ca.vertcat(a0 - h0, a1 - h1) * par[0],
                         np.vstack([knots[:, :-1], knots[:, 1:]])[:, interval_free],
                         h[None, interval_free], 0.0, 0.0)]
    lim, vel = ca.DM(acceleration_limits), ca.DM(velocity_limits)
    loc = ca.SX.sym("l", n + 1)  # q'', w: q'' is linear in s, the knots bound it everywhere
    rows = ca.vertcat(loc[:n] / lim - loc[n] ** 2, -loc[:n] / lim - loc[n] ** 2)
    var = np.vstack([layout.knot_qss, np.full((1, layout.n_knots), layout.u)])[:, knot_free]
    blocks.append(make_block("interior |q''| <= qdd_max w^2 (eq. 10 in s)", "pp_accel",
                             [loc, ca.SX.sym("par", 0)], rows, var, np.zeros((0, 1)),
                             -np.inf, 0.0))
    loc, par = ca.SX.sym("l", 4 * n + 1), ca.SX.sym("par", 1)  # q'_k, q''_k, q'_k+1, q''_k+1, w
    d0, a0, d1, a1, w = ca.vertsplit(loc, [0, n, 2 * n, 3 * n, 4 * n, 4 * n + 1])
    rows = []
    for f in _VELOCITY_SAMPLES:  # q'(τ) = q'_0 + q''_0 τ + (q''_1 − q''_0) τ² / (2 h)
        tau = f * par[0]
        d_f = d0 + a0 * tau + (a1 - a0) / par[0] * tau**2 / 2.0
        rows += [d_f / vel - w, -d_f / vel - w]
    var = np.vstack([layout.knot_qs[:, :-1], layout.knot_qss[:, :-1], layout.knot_qs[:, 1:],
                     layout.knot_qss[:, 1:], np.full((1, layout.n_knots - 1), layout.u)])
    blocks.append(make_block("interior |q'| <= qd_max w (eq. 10 in s)", "pp_velocity",
                             [loc, par], ca.vertcat(*rows), var[:, interval_free],
                             h[None, interval_free],
                             -np.inf, 0.0))
    loc = ca.SX.sym("l", n + 1)
    rows = ca.vertcat(loc[:n] / vel - loc[n], -loc[:n] / vel - loc[n])
    var = np.array([*layout.knot_qs[:, -1], layout.u])[:, None]
    blocks.append(make_block("interior |q'| <= qd_max w (last knot)", "pp_velocity_last",
                             [loc, ca.SX.sym("par", 0)], rows, var, np.zeros((0, 1)),
                             -np.inf, 0.0))
    return blocks


def _ramp_points(layout, ramp: int) -> tuple[np.ndarray, np.ndarray]:
    """Column masks of ramp ``ramp``'s grid (n_r + 1,): the rest node and the junction node."""
    cols = layout.ramp_grid[ramp].shape[1]
    rest, junction = np.zeros(cols, dtype=bool), np.zeros(cols, dtype=bool)
    rest[0 if ramp == 0 else -1] = True
    junction[-1 if ramp == 0 else 0] = True
    return rest, junction


def ramp_blocks(dyn: CasadiDynamics, layout, tube_par: np.ndarray, tube_between: np.ndarray,
                kappa: tuple[float, float], tau_limit: np.ndarray, effort: np.ndarray,
                acceleration_limits: np.ndarray, speed_scale_mps: float,
                curvature_speed_mps: np.ndarray) -> list[ConstraintBlock]:
    """Time-domain blocks of both ramps (as ``plan_time_optimal``'s end stages).
    ``tube_par``: (16, P) at the ramps' free grid points then midpoints, in the order of
    ``ramp_tube_points``; ``tube_between``: (32, 2 n_r) per interval (``ramp_intervals``);
    ``kappa``: κ_max [1/m] of each ramp (inf: none); ``curvature_speed_mps``: (P,) the speed
    that scales each curvature row."""
    n, nz = layout.n_joints, 3 * layout.n_joints
    grid, mid = layout.ramp_grid, layout.ramp_mid
    no_par = np.zeros((0, 1))
    par0 = ca.SX.sym("par", 0)
    # eq. 3 Simpson defect + Hermite midpoint; X = [q; q̇], F = [q̇; q̈]
    loc = ca.SX.sym("l", 3 * nz + 1)
    zk, zm, zk1, h = loc[:nz], loc[nz:2 * nz], loc[2 * nz:3 * nz], DT_REF_S * loc[3 * nz]
    simpson = zk1[:2 * n] - zk[:2 * n] - h / 6.0 * (zk[n:] + 4.0 * zm[n:] + zk1[n:])
    hermite_mid = zm[:2 * n] - 0.5 * (zk[:2 * n] + zk1[:2 * n]) - h / 8.0 * (zk[n:] - zk1[n:])
    var = ramp_intervals(layout)
    blocks = [make_block("ramp collocation defect (Simpson eq. 3 / Hermite midpoint)",
                         "pp_ramp_defect", [loc, par0], ca.vertcat(simpson, hermite_mid), var,
                         no_par, 0.0, 0.0)]
    z = ca.SX.sym("z", nz)
    points = np.hstack([grid[0], mid[0], grid[1], mid[1]])
    lim = (tau_limit / effort)[:, None]
    blocks.append(make_block("ramp torque bound (eq. 10, u / effort)", "pp_ramp_torque",
                             [z, par0], dyn.rnea(z[:n], z[n:2 * n], z[2 * n:]) / effort,
                             points, no_par, -lim, lim))
    loc, par1 = ca.SX.sym("l", 2 * n + 1), ca.SX.sym("par", 1)  # q, q̇, u; 1 / v_ref²
    speed = ca.sumsqr(dyn.tcp(loc[:n], loc[n:2 * n])[2]) * loc[2 * n] ** 2 * par1[0] - 1.0
    free = [~np.logical_or(*_ramp_points(layout, r)) for r in range(2)]
    var = np.hstack([np.vstack([grid[r][:2 * n, free[r]],
                                np.full((1, int(free[r].sum())), layout.u)]) for r in range(2)])
    blocks.append(make_block("ramp tool speed <= v_d (end stages)", "pp_ramp_speed",
                             [loc, par1], speed, var, np.full((1, 1), 1.0 / speed_scale_mps**2),
                             -np.inf, 0.0))
    q, par = ca.SX.sym("q", n), ca.SX.sym("par", TUBE_PARAMS)
    blocks.append(make_block("ramp path tolerance", "pp_ramp_tube", [q, par],
                             tube_expr(dyn.tcp(q, ca.SX.zeros(n))[0], par),
                             ramp_tube_points(layout)[:n], tube_par, -np.inf, 1.0))
    blocks.append(_ramp_acceleration_block(layout, acceleration_limits))
    blocks += _ramp_between_blocks(dyn, layout, tube_between, speed_scale_mps)
    if np.all(np.isfinite(kappa)):
        blocks.append(_ramp_curvature_block(dyn, layout, kappa, curvature_speed_mps))
    return blocks


def ramp_intervals(layout) -> np.ndarray:
    """(9n + 1, 2 n_r) ramp interval locals: z_k, z_{k+½}, z_{k+1}, Δt (ramp 0, then 1)."""
    grid, mid = layout.ramp_grid, layout.ramp_mid
    return np.hstack([np.vstack([grid[r][:, :-1], mid[r], grid[r][:, 1:],
                                 np.full((1, mid[r].shape[1]), layout.ramp_dt[r])])
                      for r in range(2)])


def ramp_between_q(z_k, z_m, z_k1, h, n: int) -> list:
    """q at τ = ``_TUBE_SAMPLES`` h of eq. 12 (q from q̇ at k, k+½, k+1); arithmetic only."""
    return [hermite_simpson_cubic(z_k[:n], z_k[n:2 * n], z_m[n:2 * n], z_k1[n:2 * n], h,
                                  f * h)[0] for f in _TUBE_SAMPLES]


def _ramp_between_blocks(dyn: CasadiDynamics, layout, tube_between: np.ndarray,
                         speed_scale_mps: float) -> list[ConstraintBlock]:
    """Ramp tube rows between the knots (``_TUBE_SAMPLES``; ``tube_between``:
    (32, 2 n_r)), and a monotone tool speed: non-decreasing on the first stage,
    non-increasing on the last (‖J_v q̇‖² at consecutive grid points, scaled by
    1 / v_scale²)."""
    n, nz = layout.n_joints, 3 * layout.n_joints
    loc = ca.SX.sym("l", 3 * nz + 1)
    par = ca.SX.sym("par", 2 * TUBE_PARAMS)
    zk, zm, zk1, h = loc[:nz], loc[nz:2 * nz], loc[2 * nz:3 * nz], DT_REF_S * loc[3 * nz]
    rows = [tube_expr(dyn.tcp(q, ca.SX.zeros(n))[0], par[i * TUBE_PARAMS:(i + 1) * TUBE_PARAMS])
            for i, q in enumerate(ramp_between_q(zk, zm, zk1, h, n))]
    blocks = [make_block("ramp path tolerance between knots (eq. 12 at h/4, 3h/4)",
                         "pp_ramp_tube_between", [loc, par], ca.vertcat(*rows),
                         ramp_intervals(layout), tube_between, -np.inf, 1.0)]
    loc, par = ca.SX.sym("l", 4 * n), ca.SX.sym("par", 1)  # q, q̇ at k and k+1; sign
    rise = (ca.sumsqr(dyn.tcp(loc[2 * n:3 * n], loc[3 * n:])[2])
            - ca.sumsqr(dyn.tcp(loc[:n], loc[n:2 * n])[2])) * par[0] / speed_scale_mps**2
    grid = layout.ramp_grid
    var = np.hstack([np.vstack([grid[r][:2 * n, :-1], grid[r][:2 * n, 1:]]) for r in range(2)])
    m = grid[0].shape[1] - 1
    sign = np.concatenate([np.ones(m), -np.ones(m)])[None, :]
    blocks.append(make_block("ramp tool speed monotone (speed-up / slow-down stages)",
                             "pp_ramp_monotone", [loc, par], rise, var, sign, 0.0, np.inf))
    return blocks


def ramp_tube_points(layout) -> np.ndarray:
    """(3n, P) ramp points with tube rows: grid points but the two waypoint nodes of each
    ramp, then all midpoints."""
    grid, mid = layout.ramp_grid, layout.ramp_mid
    free = [~np.logical_or(*_ramp_points(layout, r)) for r in range(2)]
    return np.hstack([grid[0][:, free[0]], grid[1][:, free[1]], mid[0], mid[1]])


def ramp_tube_stage(layout) -> np.ndarray:
    """(P,) 0 (first stage) or 1 (last stage) for each of ``ramp_tube_points``."""
    n_free = layout.ramp_grid[0].shape[1] - 2
    n_mid = layout.ramp_mid[0].shape[1]
    return np.concatenate([np.zeros(n_free), np.ones(n_free), np.zeros(n_mid),
                           np.ones(n_mid)]).astype(int)


def _ramp_acceleration_block(layout, acceleration_limits: np.ndarray) -> ConstraintBlock:
    """q̈ between the ramp knots: the quadratic through q̈_k, q̈_{k+½}, q̈_{k+1} (eq. 12) at
    τ = h/6, h/3, 2h/3, 5h/6 within ±q̈_max (with the knots: |q̈| ≤ (1 + 1/24) q̈_max)."""
    n = layout.n_joints
    loc, rows, limit = acceleration_between_knots(acceleration_limits)
    grid, mid = layout.ramp_grid, layout.ramp_mid
    var = np.hstack([np.vstack([grid[r][2 * n:, :-1], mid[r][2 * n:], grid[r][2 * n:, 1:]])
                     for r in range(2)])
    return make_block("ramp acceleration between knots (eq. 12 at h/6 ... 5h/6)",
                      "pp_ramp_accel_between", [loc, ca.SX.sym("par", 0)], rows,
                      var, np.zeros((0, 1)), -limit, limit)


def _ramp_curvature_block(dyn: CasadiDynamics, layout, kappa: tuple[float, float],
                          speed_mps: np.ndarray) -> ConstraintBlock:
    """‖v × a‖² ≤ κ_max² ‖v‖⁶ at the ramps' grid points (but the rest and junction nodes) and
    midpoints, each scaled by 1 / (κ_max² v_p⁶), v_p its ``speed_mps``."""
    n = layout.n_joints
    z, par = ca.SX.sym("z", 3 * n), ca.SX.sym("par", 2)
    v = dyn.tcp(z[:n], z[n:2 * n])[2]
    a = dyn.tcp_acceleration(z[:n], z[n:2 * n], z[2 * n:])
    expr = (ca.sumsqr(ca.cross(v, a)) - par[0] * ca.sumsqr(v) ** 3) * par[1]
    points = ramp_tube_points(layout)
    k = np.asarray(kappa, dtype=float)[ramp_tube_stage(layout)]
    params = np.vstack([k**2, 1.0 / (k**2 * speed_mps**6)])
    return make_block("ramp path curvature (|v x a| <= kappa_max |v|^3)", "pp_ramp_curvature",
                      [z, par], expr, points, params, -np.inf, 0.0)


def junction_blocks(layout) -> list[ConstraintBlock]:
    """Ramp ↔ interior at waypoints 1 and N−1: q̇ w = q', q̈ w² = q'' (q is the fixed
    waypoint in both)."""
    n = layout.n_joints
    loc = ca.SX.sym("l", 4 * n + 1)  # ramp q̇, q̈; knot q', q''; w
    qd, qdd, qs, qss, w = ca.vertsplit(loc, [0, n, 2 * n, 3 * n, 4 * n, 4 * n + 1])
    rows = ca.vertcat(qd * w - qs, qdd * w**2 - qss)
    cols = [np.concatenate([node[n:], layout.knot_qs[:, k], layout.knot_qss[:, k], [layout.u]])
            for node, k in ((layout.ramp_grid[0][:, -1], 0), (layout.ramp_grid[1][:, 0], -1))]
    return [make_block("junction ramp / interior (qd w = q', qdd w^2 = q'')", "pp_junction",
                       [loc, ca.SX.sym("par", 0)], rows, np.stack(cols, axis=1),
                       np.zeros((0, 1)), 0.0, 0.0)]
