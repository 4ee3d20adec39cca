"""Initial guess: a joint path q(s) in the tool's arc length s [m] through the waypoints, and a
rest-to-speed time law on the two ramp stages."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

_SAMPLES_PER_STAGE = 24  # FK samples per stage of the arc-length re-parametrization


@dataclass(frozen=True)
class ArcLengthGuess:
    """q(s): joint spline [rad] in the arc length s [m] of the tool, the waypoints at
    ``waypoint_s`` (cumulative stage lengths l_p of the waypoint curve, eq. 7)."""

    spline: CubicSpline  # s [m] -> q [rad]
    waypoint_s: np.ndarray  # (N+1,) [m]


def arc_length_guess(tcp: ca.Function, waypoints: np.ndarray, points_tcp: np.ndarray,
                     stage_lengths_m: np.ndarray) -> ArcLengthGuess:
    """The joint spline through ``waypoints`` (chord-length parameter of the TCP points),
    re-parametrized per stage by its TCP arc length (FK on dense samples) and scaled so that
    stage p is ``stage_lengths_m[p]`` long; ``tcp`` is ``CasadiDynamics.tcp``."""
    chords = np.linalg.norm(np.diff(points_tcp, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(chords)])
    base = CubicSpline(u, waypoints, bc_type="not-a-knot" if u.size > 3 else "natural")
    frac = np.linspace(0.0, 1.0, _SAMPLES_PER_STAGE + 1)
    uu = (u[:-1, None] + np.diff(u)[:, None] * frac[None, :]).ravel()  # (N, m+1) stage rows
    q = base(uu)
    p = np.asarray(tcp.map(uu.size)(q.T, np.zeros_like(q.T))[0]).T.reshape(
        u.size - 1, frac.size, 3)
    step = np.linalg.norm(np.diff(p, axis=1), axis=2)  # (N, m)
    local = np.concatenate([np.zeros((step.shape[0], 1)), np.cumsum(step, axis=1)], axis=1)
    local = local / local[:, -1:] * stage_lengths_m[:, None]  # eq. 7: stage p is l_p long
    waypoint_s = np.concatenate([[0.0], np.cumsum(stage_lengths_m)])
    s = (waypoint_s[:-1, None] + local).reshape(-1)
    keep = np.concatenate([np.ones(1, dtype=bool),
                           np.tile(np.r_[False, np.ones(frac.size - 1, dtype=bool)],
                                   u.size - 1)[1:]])  # drop the duplicated stage starts
    q = q.reshape(-1, q.shape[-1])
    return ArcLengthGuess(CubicSpline(s[keep], q[keep]), waypoint_s)


def ramp_law(tau: np.ndarray, start: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised rest-to-speed law f(τ) = 2τ³ − τ⁴ on τ ∈ [0, 1] (f(1) = 1, f'(0) = f''(0) =
    0, f'(1) = 2, f''(1) = 0) and its derivatives; ``start=False``: the mirrored speed-to-rest
    law 1 − f(1 − τ). On a stage of length l in T = 2 l / v it reaches v with s̈ = 0."""
    x = tau if start else 1.0 - tau
    f, d1, d2 = 2 * x**3 - x**4, 6 * x**2 - 4 * x**3, 12 * x - 12 * x**2
    return (f, d1, d2) if start else (1.0 - f, d1, -d2)
