"""FATROP vs IPOPT on the 44-waypoint UR10 time-optimal NLP, in a stage-wise (OCP) form.

Run from an empty scratch folder (CasADi's fatrop interface may write debug files into the
working directory), with the project installed:

    python /path/to/benchmarks/fatrop_experiment.py [fatrop|ipopt_custom|ipopt_auto|all] \
        [mu_init=1e-2] [max_iter=500] [expand=0|1] [jit=1] [-v]

Measured (2026-12-17, 2-core machine, one core busy; the issue's question "is FATROP faster on
the real problem?"): FATROP detects the structure (N = 430, nx = 20, nu = 12/13) but does not
converge: 1001 iterations, 221 s solve and 36 s build with defaults (T_f +0.3 % off the
optimum); mu_init 1e-2 / 1e-3: 501 iterations unconverged; convexify_strategy=eigen-clip fails
at iteration 9. Its Riccati solve is ~37 ms per iteration (MUMPS in the project's form: ~70 ms),
but the fatrop nlpsol takes no custom Hessian (``hess_lag``), so CasADi's own derivatives cost
~170 ms per iteration. IPOPT on this eliminated form reproduces the project's optimum to 1e-9
(v_d 0.2509992, T_f 1.9332773) in 39 iterations but 6.3–6.6 s against the project form's 4.2 s
(denser midpoint path-tolerance Hessians).

Formulation (same problem as planners/trajectory/collocation.py::plan_time_optimal with
between_knots=False, midpoint torques unbounded (the project's lazy re-solve is not triggered on
this case), curvature_bound=None):
  state  x_k = (q_k, qd_k, qdd_k, h_k, v_d)            (20)   k = 0..N
  control u_k = (qdd_{k+1/2}, qdd_{k+1} [, h_next])    (12 or 13; h_next on a stage's last interval)
  x_{k+1} = f(x_k, u_k): explicit Hermite-Simpson (midpoint eliminated), h_{k+1} = h_k inside a
  stage, = h_next at a stage start; v_d carried.
Row order per stage k: gap x_{k+1} - f(x_k, u_k), then path constraints of (x_k, u_k).
"""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np

from planners.cartesian_path import piece_arc_lengths
from planners.programs import weave_waypoints
from planners.robot import load_robot
from planners.trajectory import waypoint_curve
from planners.trajectory.collocation import (
    _DT_REF_S,
    DT_BOUNDS_S,
    SIGMA_RANGE,
    _foot_parameters,
    _guess_points,
    _ipopt_options,
    _make_layout,
    _piece_coefficients,
    _single_threaded_blas,
    _speed_masks,
    _stage_of_grid,
    spline_guess,
)
from planners.trajectory.dynamics import build_dynamics
from planners.trajectory.nlp_blocks import ConstraintBlock, assemble_nlp, default_cache_dir

NX = 20
IQ, IQD, IQDD, IH, IV = slice(0, 6), slice(6, 12), slice(12, 18), 18, 19


def hs_step(n, xk, am, a1, h):
    """Explicit Hermite-Simpson step: q_{k+1}, qd_{k+1}, q_m, qd_m."""
    q, qd, a = xk[:n], xk[n:2 * n], xk[2 * n:3 * n]
    qd1 = qd + h / 6.0 * (a + 4.0 * am + a1)
    qdm = 0.5 * (qd + qd1) + h / 8.0 * (a - a1)
    q1 = q + h / 6.0 * (qd + 4.0 * qdm + qd1)
    qm = 0.5 * (q + q1) + h / 8.0 * (qd - qd1)
    return q1, qd1, qm, qdm


class Problem:
    def __init__(self, robot, waypoints, torque_fraction=0.7, path_tolerance_m=1e-3,
                 intervals_per_stage=10):
        t0 = time.perf_counter()
        n = robot.nq
        assert n == 6
        dyn = build_dynamics(robot.model, robot.tcp_frame_id)
        tau_max = torque_fraction * robot.effort_limits
        effort = robot.effort_limits
        guess = spline_guess(robot, waypoints, tau_max)
        n_stages = waypoints.shape[0] - 1
        layout = _make_layout(n, np.full(n_stages, intervals_per_stage))
        constrained, ramp = _speed_masks(layout, True)
        points_tcp = np.array([robot.tcp_pose(q).translation for q in waypoints])
        curve = waypoint_curve(points_tcp)
        K = layout.n_grid
        N = K - 1
        self.N, self.K, self.layout = N, K, layout
        stage_int = layout.stage_of_interval  # (N,)
        # interval k is the last of its stage and not the last interval: u_k carries h_next
        has_hn = np.zeros(N, dtype=bool)
        has_hn[layout.waypoint_index[1:-1] - 1] = True
        nu = 12 + has_hn.astype(int)
        # variable layout x0 u0 x1 u1 ... xN
        ix = np.zeros((K, NX), dtype=int)
        iu = []
        off = 0
        for k in range(K):
            ix[k] = np.arange(off, off + NX)
            off += NX
            if k < N:
                iu.append(np.arange(off, off + nu[k]))
                off += nu[k]
        nv = off
        self.nv, self.ix, self.iu = nv, ix, iu
        iu12 = np.array([u[:12] for u in iu])  # (N, 12)
        # source of h_{k+1}: x_k.h inside a stage, u_k.h_next at a stage start
        h_src = np.array([iu[k][12] if has_hn[k] else ix[k, IH] for k in range(N)])

        blocks, stage_of_item, is_gap = [], [], []

        def add(block, stages, gap=False):
            blocks.append(block)
            stage_of_item.append(np.asarray(stages, dtype=int))
            is_gap.append(gap)

        # --- gap: x_{k+1} - f(x_k, u_k) ---
        loc = ca.SX.sym("l", NX + 12 + NX + 1)
        xk, uk, xk1, hs = loc[:NX], loc[NX:NX + 12], loc[NX + 12:2 * NX + 12], loc[-1]
        h = _DT_REF_S * xk[IH]
        q1, qd1, _, _ = hs_step(n, xk, uk[:6], uk[6:12], h)
        f = ca.vertcat(q1, qd1, uk[6:12], hs, xk[IV])
        par0 = ca.SX.sym("p", 0)
        var = np.vstack([ix[:-1].T, iu12.T, ix[1:].T, h_src[None, :]])
        add(ConstraintBlock("gap", ca.Function("gap", [loc, par0], [xk1 - f]), var,
                            np.zeros((0, N)), np.zeros((NX, N)), np.zeros((NX, N))),
            np.arange(N), gap=True)

        # --- midpoint q, qd bounds (q_m, qd_m explicit in x_k, u_k) ---
        loc = ca.SX.sym("l", NX + 12)
        xk, uk = loc[:NX], loc[NX:]
        _, _, qm, qdm = hs_step(n, xk, uk[:6], uk[6:12], _DT_REF_S * xk[IH])
        var = np.vstack([ix[:-1].T, iu12.T])
        lo = np.concatenate([robot.position_lower, -robot.velocity_limits])[:, None]
        hi = np.concatenate([robot.position_upper, robot.velocity_limits])[:, None]
        add(ConstraintBlock("mid_bounds", ca.Function("mid", [loc, par0], [ca.vertcat(qm, qdm)]),
                            var, np.zeros((0, N)), np.repeat(lo, N, 1), np.repeat(hi, N, 1)),
            np.arange(N))

        # --- torque at grid points ---
        z = ca.SX.sym("z", 18)
        tau = dyn.rnea(z[:6], z[6:12], z[12:18]) / effort
        var = ix[:, :18].T
        add(ConstraintBlock("torque", ca.Function("torque", [z, par0], [tau]), var,
                            np.zeros((0, K)), np.repeat((-tau_max / effort)[:, None], K, 1),
                            np.repeat((tau_max / effort)[:, None], K, 1)), np.arange(K))

        # --- tool speed at grid points ---
        x0_z, v_guess = _guess_points(dyn, layout, guess, constrained | ramp)
        loc, par = ca.SX.sym("l", 13), ca.SX.sym("par", 1)
        v_tcp = dyn.tcp(loc[:6], loc[6:12])[2]
        speed = (ca.sumsqr(v_tcp) - loc[12] ** 2) * par[0]
        for name, mask, low in (("speed", constrained, 0.0), ("ramp_speed", ramp, -np.inf)):
            f_speed = ca.Function(name, [loc, par], [speed])
            nodes = np.flatnonzero(mask)
            var = np.vstack([ix[nodes, :12].T, ix[nodes, IV][None, :]])
            add(ConstraintBlock(name, f_speed, var, np.full((1, nodes.size), 1 / v_guess**2),
                                np.full((1, nodes.size), low), np.zeros((1, nodes.size))), nodes)

        # --- path tolerance at grid points and midpoints ---
        self.path = path_tolerance_m is not None
        if self.path:
            par = ca.SX.sym("par", 16)
            sig0, coef, sig_range = par[0], ca.reshape(par[1:13], 3, 4), par[13:15]

            def curve_at(sig):
                return coef[:, 0] + sig * (coef[:, 1] + sig * (coef[:, 2] + sig * coef[:, 3]))

            def deviation(p_q):
                dc0 = coef[:, 1] + sig0 * (2.0 * coef[:, 2] + 3.0 * sig0 * coef[:, 3])
                sig = sig0 + ca.dot(p_q - curve_at(sig0), dc0) / ca.sumsqr(dc0)
                sig = ca.fmin(ca.fmax(sig, sig_range[0]), sig_range[1])
                return ca.sumsqr(p_q - curve_at(sig)) * par[15]

            n_points = 2 * K - 1
            stage_of_point = np.concatenate([_stage_of_grid(layout), stage_int])
            pts = np.asarray(dyn.tcp.map(n_points)(x0_z[:6], x0_z[6:12])[0]).T
            ranges = np.array([[SIGMA_RANGE[0]], [SIGMA_RANGE[1]]]).repeat(n_points, axis=1)
            ranges[0, stage_of_point == 0] = 0.0
            ranges[1, stage_of_point == n_stages - 1] = 1.0
            params = np.vstack([_foot_parameters(curve, pts, stage_of_point)[None, :],
                                _piece_coefficients(curve)[:, stage_of_point], ranges,
                                np.full((1, n_points), 1.0 / path_tolerance_m**2)])
            qv = ca.SX.sym("q", 6)
            f_pg = ca.Function("path_grid", [qv, par],
                               [deviation(dyn.tcp(qv, ca.SX.zeros(6))[0])])
            add(ConstraintBlock("path_grid", f_pg, ix[:, :6].T, params[:, :K],
                                np.full((1, K), -np.inf), np.ones((1, K))), np.arange(K))
            loc = ca.SX.sym("l", NX + 12)
            xk, uk = loc[:NX], loc[NX:]
            _, _, qm, _ = hs_step(n, xk, uk[:6], uk[6:12], _DT_REF_S * xk[IH])
            f_pm = ca.Function("path_mid", [loc, par], [deviation(dyn.tcp(qm, ca.SX.zeros(6))[0])])
            add(ConstraintBlock("path_mid", f_pm, np.vstack([ix[:-1].T, iu12.T]), params[:, K:],
                                np.full((1, N), -np.inf), np.ones((1, N))), np.arange(N))

        # --- stage length (eq. 7) on constant-speed stages, at the stage's first node ---
        speed_stages = np.array([constrained[layout.waypoint_index[p]:
                                             layout.waypoint_index[p + 1] + 1].all()
                                 for p in range(n_stages)])
        stages = np.flatnonzero(speed_stages)
        nodes = layout.waypoint_index[stages]
        loc, par = ca.SX.sym("l", 2), ca.SX.sym("par", 2)
        length = (par[1] * _DT_REF_S * loc[0] * loc[1] - par[0]) / par[0]
        var = np.vstack([ix[nodes, IH], ix[nodes, IV]])
        params = np.vstack([piece_arc_lengths(curve)[stages], layout.intervals[stages]])
        add(ConstraintBlock("stage_length", ca.Function("length", [loc, par], [length]), var,
                            params, np.zeros((1, nodes.size)), np.zeros((1, nodes.size))), nodes)

        # --- variable bounds ---
        lbx, ubx = np.full(nv, -np.inf), np.full(nv, np.inf)
        for k in range(K):
            lbx[ix[k, :18]] = np.concatenate([robot.position_lower, -robot.velocity_limits,
                                              -robot.acceleration_limits])
            ubx[ix[k, :18]] = np.concatenate([robot.position_upper, robot.velocity_limits,
                                              robot.acceleration_limits])
            lbx[ix[k, IH]], ubx[ix[k, IH]] = DT_BOUNDS_S[0] / _DT_REF_S, DT_BOUNDS_S[1] / _DT_REF_S
            lbx[ix[k, IV]] = 0.0
        for k in range(N):
            lbx[iu[k][:6]], ubx[iu[k][:6]] = -robot.acceleration_limits, robot.acceleration_limits
        for p, k in enumerate(layout.waypoint_index):
            lbx[ix[k, IQ]] = ubx[ix[k, IQ]] = waypoints[p]
        for k in (0, N):
            lbx[ix[k, 6:18]] = ubx[ix[k, 6:18]] = 0.0

        # --- initial guess ---
        x0 = np.zeros(nv)
        zg, zm = x0_z[:, :K], x0_z[:, K:]
        dt_stage = np.diff(guess.knot_times_s) / layout.intervals / _DT_REF_S
        h_node = np.concatenate([dt_stage[stage_int], [dt_stage[-1]]])
        for k in range(K):
            x0[ix[k, :18]] = zg[:, k]
            x0[ix[k, IH]] = h_node[k]
            x0[ix[k, IV]] = v_guess
            if k < N:
                x0[iu[k][:6]] = zm[12:18, k]
                x0[iu[k][6:12]] = zg[12:18, k + 1]
                if has_hn[k]:
                    x0[iu[k][12]] = h_node[k + 1]
        self.x0 = np.clip(x0, lbx, ubx)
        self.lbx, self.ubx = lbx, ubx
        w = np.zeros(nv)
        w[ix[:-1, IH]] = _DT_REF_S  # T_f = sum_k h_k
        self.weights = w
        self.blocks, self.stage_of_item, self.is_gap = blocks, stage_of_item, is_gap
        self.dyn, self.robot = dyn, robot
        self.setup_s = time.perf_counter() - t0

    # rows in stage order: stage k -> [gap_k, path rows of (x_k, u_k)]
    def permutation(self):
        keys = []
        row = 0
        for b, st, gap in zip(self.blocks, self.stage_of_item, self.is_gap, strict=True):
            m = b.rows_per_item
            stage = np.repeat(st, m)
            keys.append(np.stack([stage, np.full(stage.size, 0 if gap else 1),
                                  np.arange(row, row + stage.size)], axis=1))
            row += stage.size
        keys = np.concatenate(keys)
        perm = np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0]))
        gap_rows = keys[perm, 1] == 0
        return perm, gap_rows

    def plain_nlp(self, permute=True):
        """MX graph of mapped SX blocks (CasADi derives the derivatives itself)."""
        x = ca.MX.sym("x", self.nv)
        parts, lbg, ubg = [], [], []
        for b in self.blocks:
            n_l = b.var_index.shape[0]
            local = ca.reshape(x[b.var_index.ravel("F").tolist()], n_l, b.items)
            parts.append(ca.vec(b.function.map(b.items)(local, ca.DM(b.params))))
            lbg.append(b.lower.ravel("F"))
            ubg.append(b.upper.ravel("F"))
        g = ca.vertcat(*parts)
        lbg, ubg = np.concatenate(lbg), np.concatenate(ubg)
        eq = None
        if permute:
            perm, eq = self.permutation()
            g = g[perm.tolist()]
            lbg, ubg = lbg[perm], ubg[perm]
        return {"x": x, "f": ca.dot(ca.DM(self.weights), x), "g": g}, lbg, ubg, eq

    def report(self, xs):
        ix = self.ix
        v = xs[ix[0, IV]]
        tf = float(np.sum(xs[ix[:-1, IH]]) * _DT_REF_S)
        return v, tf


def solve_fatrop(P, opts_extra=None, expand=True, verbose=False, casadi_opts=None):
    t0 = time.perf_counter()
    nlp, lbg, ubg, eq = P.plain_nlp(permute=True)
    fopts = {"tol": 1e-8, "print_level": 5 if verbose else 0, "max_iter": 500}
    fopts.update(opts_extra or {})
    opts = {"structure_detection": "auto", "equality": [bool(e) for e in eq], "expand": expand,
            "fatrop": fopts, "print_time": False}
    opts.update(casadi_opts or {})
    S = ca.nlpsol("fatrop_solver", "fatrop", nlp, opts)
    t_build = time.perf_counter() - t0
    sol, st, t_solve = _solve_timed(S, P, lbg, ubg)
    xs = np.asarray(sol["x"]).ravel()
    g = np.asarray(sol["g"]).ravel()
    viol = max(np.max(np.maximum(lbg - g, 0)), np.max(np.maximum(g - ubg, 0)),
               np.max(np.maximum(P.lbx - xs, 0)), np.max(np.maximum(xs - P.ubx, 0)))
    return dict(solver="fatrop", status=st.get("return_status"), success=st.get("success"),
                iters=st.get("iter_count"), build_s=t_build, solve_s=t_solve,
                v_d=P.report(xs)[0], T_f=P.report(xs)[1], max_viol=viol,
                structure=(f"N={st.get('N')} nx={sorted(set(st.get('nx')))} "
                           f"nu={sorted(set(st.get('nu')))} sum(ng)={sum(st.get('ng'))}"),
                fatrop=st.get("fatrop"), x=xs)


def _solve_timed(solver, P, lbg, ubg):
    """One solve from the problem's start point: (solution, stats, wall time [s])."""
    t0 = time.perf_counter()
    sol = solver(x0=P.x0, lbx=P.lbx, ubx=P.ubx, lbg=lbg, ubg=ubg)
    return sol, solver.stats(), time.perf_counter() - t0


def solve_ipopt(P, custom=True, expand=False, verbose=False, extra=None, jit=False):
    t0 = time.perf_counter()
    opts = _ipopt_options(True, 1e-8, 1000, verbose)  # the planner's IPOPT settings
    opts.update(extra or {})
    if custom:  # the project's block derivatives (nlp_blocks.assemble_nlp), original row order
        B = assemble_nlp(P.nv, P.weights, P.blocks, jit, default_cache_dir() if jit else None)
        opts.update(B.options)
        nlp, lbg, ubg = B.problem, B.lbg, B.ubg
    else:
        nlp, lbg, ubg, _ = P.plain_nlp(permute=True)
        opts["expand"] = expand
    S = ca.nlpsol("ipopt_solver", "ipopt", nlp, opts)
    t_build = time.perf_counter() - t0
    sol, st, t_solve = _solve_timed(S, P, lbg, ubg)
    xs = np.asarray(sol["x"]).ravel()
    tf = {k: st.get(k) for k in ("t_wall_nlp_jac_g", "t_wall_nlp_hess_l", "t_wall_nlp_g",
                                 "t_wall_nlp_f", "t_wall_nlp_grad_f", "t_wall_total")}
    return dict(solver="ipopt" + ("_custom" if custom else "_auto"), status=st["return_status"],
                success=st["success"], iters=st["iter_count"], build_s=t_build, solve_s=t_solve,
                v_d=P.report(xs)[0], T_f=P.report(xs)[1], timings=tf, x=xs)


def _parse(args):
    """key=value pairs -> dict (numbers converted)."""
    out = {}
    for a in args:
        k, v = a.split("=", 1)
        for conv in (int, float):
            try:
                v = conv(v)
                break
            except ValueError:
                pass
        if v in ("true", "false"):
            v = v == "true"
        out[k] = v
    return out


def main():
    """exp.py MODE [expand=0|1] [fatrop/ipopt option=value ...] [-v]
    MODE: fatrop | ipopt_custom (project block derivatives) | ipopt_auto (CasADi AD, same
    NLP as given to fatrop) | all."""
    args = [a for a in sys.argv[1:] if a != "-v"]
    which = args[0] if args else "all"
    kv = _parse(args[1:])
    expand = bool(kv.pop("expand", 1))
    jit = bool(kv.pop("jit", 0))
    casadi_opts = {k[7:]: kv.pop(k) for k in list(kv) if k.startswith("casadi.")}
    verbose = "-v" in sys.argv
    robot = load_robot("ur10")
    wp = weave_waypoints(robot).q
    with _single_threaded_blas():
        P = Problem(robot, wp)
        print(f"setup {P.setup_s:.2f} s, {P.nv} variables, "
              f"{sum(b.items * b.rows_per_item for b in P.blocks)} rows")
        runs = []
        if which in ("ipopt_custom", "all"):
            runs.append(solve_ipopt(P, custom=True, verbose=verbose, jit=jit,
                                    extra={f"ipopt.{k}": v for k, v in kv.items()}))
        if which in ("ipopt_auto", "all"):
            runs.append(solve_ipopt(P, custom=False, expand=expand, verbose=verbose,
                                    extra={f"ipopt.{k}": v for k, v in kv.items()}))
        if which in ("fatrop", "all"):
            runs.append(solve_fatrop(P, kv, expand=expand, verbose=verbose,
                                     casadi_opts=casadi_opts))
        for r in runs:
            r = {k: v for k, v in r.items() if k not in ("x", "nx", "nu", "ng")}
            print(r)


if __name__ == "__main__":
    main()
