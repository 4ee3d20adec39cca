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

The ramps' blocks (first and last stage) are ``planners.trajectory.path_parameter.ramp``'s.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planners.trajectory.dynamics import CasadiDynamics
from planners.trajectory.nlp_blocks import ConstraintBlock

_VELOCITY_SAMPLES = (0.0, 0.25, 0.5, 0.75)  # interior |q'| rows in each interval (τ / h)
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


QUARTER_POINTS = (0.25, 0.75)  # interior tube rows between a knot and the midpoint (τ / h)


def hermite_q(q0, d0, q1, d1, h, f):
    """q at τ = f h of the cubic Hermite polynomial of (q, q') at both ends of [0, h]."""
    return ((2 * f**3 - 3 * f**2 + 1) * q0 + (f**3 - 2 * f**2 + f) * h * d0
            + (3 * f**2 - 2 * f**3) * q1 + (f**3 - f**2) * h * d1)


def interior_blocks(dyn: CasadiDynamics, layout,
                    tube_par: tuple[np.ndarray, np.ndarray, np.ndarray],
                    kappa_sq: np.ndarray, acceleration_limits: np.ndarray,
                    velocity_limits: np.ndarray, v_ref: float,
                    free: tuple[np.ndarray, np.ndarray] | None = None) -> list[ConstraintBlock]:
    """The interior's blocks, in τ = s / ``v_ref`` [s] (knot variables q, q_τ = q' v_ref,
    q_ττ = q'' v_ref²: the units of q̇ and q̈). ``tube_par``: (16, K) at knots, (16, K-1) at
    midpoints, (32, K-1) at ``QUARTER_POINTS`` (the tube bulges between sparser rows);
    ``kappa_sq``: (K-1,) κ_max² per interval [1/m²] (inf: no curvature rows).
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
    loc, par = ca.SX.sym("l", 4 * n), ca.SX.sym("par", 1 + 2 * TUBE_PARAMS)  # q, q' at k, k+1
    q0, d0, q1, d1 = ca.vertsplit(loc, list(range(0, 4 * n + 1, n)))
    rows = [tube_expr(dyn.tcp(hermite_q(q0, d0, q1, d1, par[0], f), ca.SX.zeros(n))[0],
                      par[1 + i * TUBE_PARAMS:1 + (i + 1) * TUBE_PARAMS])
            for i, f in enumerate(QUARTER_POINTS)]
    var = np.vstack([layout.knot_q[:, :-1], layout.knot_qs[:, :-1], layout.knot_q[:, 1:],
                     layout.knot_qs[:, 1:]])
    blocks.append(make_block("interior tube between knots and midpoints (h/4, 3h/4)",
                             "pp_quarter", [loc, par], ca.vertcat(*rows),
                             var[:, interval_free],
                             np.vstack([h[None, :], tube_par[2]])[:, interval_free], -np.inf, 1.0))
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
