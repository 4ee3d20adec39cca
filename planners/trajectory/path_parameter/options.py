"""Settings of the path-parameter planner (``plan_path_parameter``), one validated dataclass."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planners.errors import PlanningError
from planners.trajectory.collocation import DEFAULT_TORQUE_FRACTION, DT_BOUNDS_S, CurvatureBound


def _default_curvature() -> CurvatureBound:
    return CurvatureBound()


@dataclass(frozen=True)
class PathParameterOptions:
    """Settings of ``plan_path_parameter`` (units in the names; checked on construction).

    Attributes:
        intervals_per_stage: cubic-spline intervals of the joint path q(s) on each
            constant-speed (interior) stage, s the tool's arc length [m].
        ramp_intervals: Hermite–Simpson time intervals of the time law on each of the two
            ramp stages (the first and last stage, rest ↔ v_d).
        ramp_degree: degree of each ramp's joint path, a Bézier curve in the ramp parameter
            (≥ 4: the rest waypoint, the junction's q, q', q'' and one free control point).
        torque_fraction: usable share of the URDF effort limits.
        path_tolerance_m: TCP distance allowed from the waypoint curve [m] (knots and
            midpoints).
        curvature_bound: bound on the TCP path curvature [1/m] (``CurvatureBound``, per run of
            stages as in ``plan_time_optimal``); ``None``: unbounded.
        dt_bounds_s: bounds on each ramp stage's Δt [s].
        tolerance: IPOPT ``tol`` and ``constr_viol_tol``.
        max_iterations: IPOPT iteration limit.
        jit: compile the constraint derivatives (C compiler); ``None``: where a compiler is
            found.
        jit_cache: keep compiled derivatives: ``True`` in ``nlp_blocks.default_cache_dir()``,
            a path: there, ``False``: compile into a temporary folder every time.
        smoothing: weight ε of the convex tie-breaker ε T_0 (R_interior + R_ramps) added
            to T_f (mean squared q̈ / q̈_max; ``planner._smoothing_matrix``); 0: none.
        free_interior_stages: constant-speed stages next to each ramp that are optimized
            with it. The rest of the interior is held on the arc-length path of the waypoint
            spline (constant speed by construction); a stage of it is freed too where that
            path leaves the tube or the curvature bound, or would limit v_d below what the
            optimized part reaches (then solved again). Programs with at most
            ``planner._HOLD_MIN_RATIO`` times this many interior stages, and ``None``: the
            whole interior is optimized.
        verbose: print IPOPT's iteration log.
    """

    intervals_per_stage: int = 4
    ramp_intervals: int = 10
    ramp_degree: int = 7
    torque_fraction: float = DEFAULT_TORQUE_FRACTION
    path_tolerance_m: float = 1e-3
    curvature_bound: CurvatureBound | None = field(default_factory=_default_curvature)
    dt_bounds_s: tuple[float, float] = DT_BOUNDS_S
    tolerance: float = 1e-8
    max_iterations: int = 1000
    jit: bool | None = None
    jit_cache: bool | str | Path = True
    smoothing: float = 1e-2
    free_interior_stages: int | None = 3
    verbose: bool = False

    def __post_init__(self) -> None:
        for name, low in (("intervals_per_stage", 1), ("ramp_intervals", 1),
                          ("ramp_degree", 4), ("max_iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise PlanningError(f"PathParameterOptions.{name} must be an int >= {low}, "
                                    f"got {value!r}")
        for name, high in (("torque_fraction", 1.0), ("path_tolerance_m", np.inf),
                           ("tolerance", 1.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value)
                    and 0.0 < value <= high):
                raise PlanningError(f"PathParameterOptions.{name} must be in (0, {high}], "
                                    f"got {value!r}")
        free = self.free_interior_stages
        if free is not None and (isinstance(free, bool) or not isinstance(free, (int, np.integer))
                                 or free < 1):
            raise PlanningError(f"PathParameterOptions.free_interior_stages must be an int "
                                f">= 1 or None, got {free!r}")
        if not (isinstance(self.smoothing, (int, float, np.floating))
                and np.isfinite(self.smoothing) and self.smoothing >= 0.0):
            raise PlanningError(f"PathParameterOptions.smoothing must be >= 0 and finite, "
                                f"got {self.smoothing!r}")
        if self.curvature_bound is not None and not isinstance(self.curvature_bound,
                                                               CurvatureBound):
            raise PlanningError(f"PathParameterOptions.curvature_bound must be a "
                                f"CurvatureBound or None, got {self.curvature_bound!r}")
        lo, hi = (float(x) for x in self.dt_bounds_s)
        if not (0.0 < lo < hi and np.isfinite(hi)):
            raise PlanningError(f"PathParameterOptions.dt_bounds_s must satisfy "
                                f"0 < low < high, got {self.dt_bounds_s}")
        for name in ("jit", "verbose"):
            value = getattr(self, name)
            if not (isinstance(value, bool) or (name == "jit" and value is None)):
                raise PlanningError(f"PathParameterOptions.{name} must be a bool, "
                                    f"got {value!r}")
        if not isinstance(self.jit_cache, (bool, str, Path)):
            raise PlanningError(f"PathParameterOptions.jit_cache must be a bool or a path, "
                                f"got {self.jit_cache!r}")
