"""Gains of the path-following + force controller, tuned for a UR10 at 125 Hz (SI units)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from math import isfinite

from planners.controller.converging_path import PROJECTION_WINDOW_M

# The tracking scales (k_fp, k_fd) per robot, from benchmarks/tune_force_loop.py (procedure
# and figures: docs/paper.md, "The force loop scheduled by contact phase"), per robot because
# the arms' best P scales differ: above the UR5's, its nominal force error grows again.
TUNED_TRACKING_SCALES: dict[str, tuple[float, float]] = {"ur10": (6.0, 8.0), "ur5": (4.0, 8.0)}


@dataclass(frozen=True)
class ControllerGains:
    """Every gain of ``PathFollowingController`` (and of the force loop it shares with the
    naive controller).

    Defaults: UR10, 125 Hz joint-velocity control, servo lag 5-9 ms, pad 4000 N/m, f_d = 10 N,
    tuned on the UR10 blade task at the speed its planner gives it (v_d ≈ 0.25 m/s, the
    ``speed_mean_mps`` of ``surface-finish evaluate``). Derivations are in the docstrings of the
    modules named per group.
    """

    # Converging path (converging_path.py, eqs. 22-23). s̄ is in [s], so β_s is a rate: the
    # lateral distance to the path decays like exp(β_s t). The tool moves along the converging
    # path's secant ahead (``travel_twist``), not along its own Y axis, so this decay no longer
    # waits for the orientation loop. A faster decay tracks the path closer but costs force
    # accuracy on the UR5's waypoint curve, where -8 keeps it below the naive controller's
    # (measured: docs/paper.md, "Figures behind the controller's defaults").
    beta_s: float = -8.0  # [1/s], < 0
    # Travel direction (converging_path.travel_chord, beyond the paper): the secant of P̄ over
    # [s̄_c, s̄_c + 2 x this], centred where the command acts: half a 125 Hz period of
    # zero-order hold (4 ms) plus the ~7 ms joint servo lag (surface_finish_env/mjcf.py).
    # 0: the point tangent P̄'(s̄_c), which tracks the planned blade task less closely
    # (measured: docs/paper.md, "Figures behind the controller's defaults").
    travel_lookahead_s: float = 0.011  # [s]
    # Reference filter (converging_path.averaged_path_derivatives, beyond the paper): eq. 23's
    # tangent, Q'' for ε_j (eqs. 27-28) and the tool axis rate of the roll feedforward are
    # those of P̄ (and n_d) averaged over s̄_c ± this, = 1 / k_p: half the time constant 2 / k_p
    # of the orientation loop, which cannot follow shorter geometry. Point values (0) alias on
    # a path with corners of a few mm: on the optimizer's path planned without the curvature
    # bound the controller without it loses the speed and the force (measured: docs/paper.md,
    # "Figures behind the controller's defaults"). 0: the paper's point values.
    reference_filter_s: float = 0.1  # [s] of s̄ (26 mm at the blade's 0.26 m/s)
    # Heading governor (heading.py, beyond the paper): the reference for tool Y turns toward t
    # about the tool axis at most this fast. Below the UR10's wrist limit (3.2 rad/s) and above
    # the blade paths' own turn rate (<= 1.6 rad/s), so it acts only where the path turns
    # faster than the tool can: a raster's U-turn, a corner, the dome's weave at 0.26 m/s.
    heading_rate_max_rad_s: float = 2.0  # [rad/s]
    # Orientation PID (orientation.py, eq. 29), j = 1 (θ) and 2 (ψ). With the feedforward the
    # error obeys ë + k_p ė + k_i e = 0 (k_d = 0): k_i = k_p² / 4 makes it critically damped.
    # The error rate is a backward difference at 125 Hz, so k_d stays 0 by default. The loop
    # only has to hold the tool's attitude (the travel does not depend on it): at 5 rad/s
    # (k_p / 2) it follows the blade path's turns (<= 1.6 rad/s) with the feedforward, while a
    # stiffer loop turns every corner and every tilt error into fast tilting of the 0.17 m
    # tool about the pad, which the lagging arm passes on to the contact force (the zigzag of
    # tests/test_cornered_path.py; measured: docs/paper.md, "Figures behind the controller's
    # defaults").
    k_p1: float = 10.0  # [1/s]
    k_p2: float = 10.0  # [1/s]
    k_d1: float = 0.0  # [-] on the backward-differenced error rate
    k_d2: float = 0.0  # [-]
    k_i1: float = 25.0  # [1/s²]
    k_i2: float = 25.0  # [1/s²]
    orientation_integral_limit: float = 0.05  # |∫e_j dt| bound [rad s]
    # Tool-axis hold (tool_axis.py, beyond the paper): roll about the tool Y axis, PI +
    # feedforward, critically damped like the orientation loop.
    k_p_axis: float = 10.0  # [1/s]
    k_i_axis: float = 25.0  # [1/s²]
    axis_integral_limit: float = 0.05  # [rad s]
    # Impedance force control (force.py, eq. 33, whose docstring derives the loop: with the
    # pad's k_c = 4000 N/m, P time constant 1 / (k_c k_fp) = 62.5 ms, k_c k_fp dt = 0.128 at
    # 125 Hz, ζ = 0.89, ω_n = 8.9 rad/s) and an integral zero at k_fd / k_fp = 5 1/s that
    # rejects the slow force drift of a path that is not exactly on the part. The integral runs
    # only within ``force_integral_band_N`` of the target.
    k_fp: float = 4e-3  # [(m/s)/N]
    k_fd: float = 2e-2  # [(m/s)/(N s)]
    force_integral_limit_N_s: float = 1.0  # |f_i| bound [N s] (k_fd f_i <= 20 mm/s)
    force_integral_band_N: float = 2.0  # integrate f_e only while |f_e| <= band [N]
    # Gains scheduled by the contact phase (force.py, ImpedanceForceControl; derivation and
    # tuning: docs/paper.md, "The force loop scheduled by contact phase"): k_fp and k_fd above
    # land and touch down; once the contact has settled they rise by these factors,
    # bumplessly, for tracking, divided by the contact's stiffness over the pad's where the
    # touch-down measures it stiffer. Defaults: the UR10's; per robot ``tuned``. (1, 1): one
    # set of gains, the paper's eq. 33 (``ControllerGains.paper()``). The settle time is
    # short because the tracking gains pay from the hand-over on, and not zero because a
    # contact that starts pressed bounces before it settles (docs/paper.md).
    tracking_k_fp_scale: float = TUNED_TRACKING_SCALES["ur10"][0]  # [-], >= 1
    tracking_k_fd_scale: float = TUNED_TRACKING_SCALES["ur10"][1]  # [-], >= 1
    tracking_settle_s: float = 0.1  # in contact within the band this long first [s]
    tracking_handover_s: float = 0.05  # blend time from landing to tracking gains [s]
    # While tracking, below this fraction of f_d the push toward the surface is capped at
    # ``landing_speed_max_mps``: a low reading may lag a tool already off the part.
    tracking_floor_fraction: float = 0.5  # [-]
    # Landing out of contact (landing.py: from 10 mm above, lands at
    # ``landing_speed_mps`` after 1.2 s).
    landing_speed_mps: float = 3e-3  # normal speed near and below the planned surface [m/s]
    landing_gain: float = 2.5  # k_a [1/s]: decay rate of the height above the margin
    landing_margin_m: float = 1e-3  # land at ``landing_speed_mps`` from this height [m]
    landing_speed_max_mps: float = 0.02  # [m/s]
    # Land first, then travel (travel_gate.py): the feed ramps up over ``travel_ramp_s`` once
    # the force reaches ``travel_force_fraction`` of the target, and down while off the part.
    travel_ramp_s: float = 0.2  # [s]; 0 disables the gate (the paper: always v_d)
    travel_force_fraction: float = 0.8  # [-]
    # End of the path: stop travelling and lift off along -Z by ``lift_off_height_m``.
    lift_off_speed_mps: float = 5e-3  # [m/s]
    lift_off_height_m: float = 0.01  # above the planned surface [m]
    # Projection (eq. 20): search window of arc length each side of the last s̄_c.
    # The one window of every windowed projection: the controllers' and the env's path state.
    projection_window_m: float = PROJECTION_WINDOW_M  # [m]
    # Damped inverse (joint_velocity.py).
    sigma_threshold: float = 0.05  # σ_min below which damping starts [Jacobian units]
    damping_max: float = 0.05  # λ at σ_min = 0 [Jacobian units]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isfinite(value):
                raise ValueError(f"ControllerGains.{f.name} must be finite, got {value}")
            if f.name == "beta_s":
                if value >= 0.0:
                    raise ValueError(f"ControllerGains.beta_s must be < 0 [1/s], got {value}")
            elif value < 0.0:
                raise ValueError(f"ControllerGains.{f.name} must be >= 0, got {value}")
        for name in ("tracking_k_fp_scale", "tracking_k_fd_scale"):
            if getattr(self, name) < 1.0:
                raise ValueError(f"ControllerGains.{name} must be >= 1, got "
                                 f"{getattr(self, name)}")
        for name in ("projection_window_m", "sigma_threshold", "landing_speed_max_mps",
                     "heading_rate_max_rad_s"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"ControllerGains.{name} must be > 0, got {getattr(self, name)}")

    @classmethod
    def tuned(cls, robot_name: str) -> ControllerGains:
        """The defaults with the tracking scales tuned for ``robot_name`` ("ur10", "ur5")."""
        if robot_name not in TUNED_TRACKING_SCALES:
            raise ValueError(f"no tuned force loop for robot {robot_name!r}; known: "
                             f"{sorted(TUNED_TRACKING_SCALES)}")
        k_fp_scale, k_fd_scale = TUNED_TRACKING_SCALES[robot_name]
        return cls(tracking_k_fp_scale=k_fp_scale, tracking_k_fd_scale=k_fd_scale)

    @classmethod
    def paper(cls) -> ControllerGains:
        """The defaults with the force loop of the paper's eq. 33: one set of gains in every
        contact phase (no tracking gains)."""
        return cls(tracking_k_fp_scale=1.0, tracking_k_fd_scale=1.0)
