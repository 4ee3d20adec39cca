"""Impedance force control along the tool Z axis (docs/paper.md §6, eq. 33).

f_e = f_c - f_d,  v_f = -k_fp f_e - k_fd f_i,  ḟ_i = f_e,

f_c the measured contact normal force [N] (positive when pressing), v_f the tool velocity along
its Z axis [m/s] (positive into the surface). Out of contact the integrator is frozen
(conditional integration): there is no force to regulate, and a winding integrator would make
the tool hit the surface at a growing speed.

Gain design (defaults in ``ControllerGains``; ``tests/test_controller_force.py`` derives every
number below from those defaults and checks it on a simulated loop). In contact
f_c = k_c (x - x_s), x the TCP depth along Z and k_c the pad's stiffness (``ToolSpec``:
4000 N/m; the arm in series is far stiffer), and the joint-velocity servo makes ẋ ≈ v_f (lag
τ ≈ 5-9 ms). Then

    ḟ_e = k_c v_f = -k_c k_fp f_e - k_c k_fd ∫ f_e dt,   s² + k_c k_fp s + k_c k_fd = 0,

    time constant of the P loop   1 / (k_c k_fp)               = 62.5 ms,
    discrete loop gain            k_c k_fp dt  (dt = 1/125 s)   = 0.128,
    natural frequency             ω_n = √(k_c k_fd)             = 8.9 rad/s,
    damping ratio                 ζ = k_c k_fp / (2 ω_n)        = 0.89,
    integral zero                 k_fd / k_fp                   = 5 1/s,

for k_fp = 4e-3 (m/s)/N, k_fd = 2e-2 (m/s)/(N s). The loop gain is well below 1 (the monotone
limit of the sampled P loop; 2 is its stability limit). The open loop k_c (k_fp s + k_fd) / s²
crosses over at 16.7 rad/s with 73° of phase margin; the ~18 ms of servo lag, sample-and-hold
and one-step delay take about 17° of it. The integral removes the steady force error of a
constant normal-velocity disturbance (a workpiece tilted against the plan, traversed at constant
speed), which P alone leaves at v / k_fp (0.5 N for 2 mm/s).

Landing: PI on this integrating plant has its zero k_fd / k_fp below ω_n, so an integrator that
runs during the build-up from 0 N overshoots (16 % in the continuous model above) and then
creeps back. The integral therefore runs only while |f_e| <= ``integral_band_N`` (2 N by
default): the build-up is the P loop's monotone first-order rise, and the PI loop takes over
near the target (overshoot below 5 %).
"""

from __future__ import annotations

from math import isfinite, pi
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from planners.controller.gains import ControllerGains

# Ringing supervision of the tracking loop (``ImpedanceForceControl._supervise``): the stiff
# loop crosses over near its corner here on the stiffest pad; the sensor's noise (0.2 N per
# sample in the scenarios that add it) passes these two high-pass stages at well below the
# threshold, and the window is a few periods of the ringing.
RINGING_HZ = 8.0  # [Hz] corner of the two first-order high-pass stages
RINGING_WINDOW_S = 0.2  # [s] time constant of the mean square
RINGING_RMS_N = 1.0  # [N] rms of the high-passed reading that halves the tracking scales


class ImpedanceForceControl:
    """Eq. 33 with a conditionally integrated, clamped f_i, and its gains scheduled by the
    contact phase (``tracking_scales`` on (k_fp, k_fd); (1, 1): the paper's one set of gains).

    Landing and touch-down run on (k_fp, k_fd): the soft loop whose build-up from 0 N is
    monotone. Once the contact has settled (in contact and |f_e| within the integral band for
    ``settle_s``), the gains rise to ``tracking_scales`` × theirs over ``handover_s``: the
    stiff loop that tracks. The hand-over is bumpless: where k_fd changes, f_i is rescaled so
    that the integral's share of v_f, k_fd f_i, is continuous, and the proportional share
    changes with f_e inside the band. Losing contact returns to the landing gains, so every
    touch-down is soft.

    The loop's gain is k_c × (k_fp, k_fd): a stiffer contact than the ``reference_stiffness``
    the scales are tuned for brings the stiff loop nearer its stability limit. With a
    reference stiffness, the touch-down measures the contact's: k_c ≈ f_c / (d_0 - d) when the
    contact has settled, d the tool's height above the planned surface along its axis [m]
    (``normal_distance_m``) and d_0 its value at the first step in contact (a registration
    offset cancels in the difference). The tracking scales are then multiplied by
    min(1, k_ref / k_c), never below the landing gains: the loop keeps the gain it was tuned
    with on a stiffer pad and is never made stiffer than tuned on a softer one.

    While tracking, a reading below ``floor_N`` caps v_f toward the surface at
    ``approach_cap_mps``: through the sensor's lag a low reading can be that of a tool already
    bouncing off the part, where the stiff loop would drive it back at k_fp f_e, far faster
    than the landing law lands.

    A reference stiffness measured low (a touch-down on a softer spot of a stiffer part) leaves
    the stiff loop nearer its limit than tuned; while tracking, a reading that rings above the
    loop's crossover (``_supervise``) halves the factor on the tracking scales, once per
    window, down to the landing gains.
    """

    def __init__(
        self, k_fp: float, k_fd: float, force_target_N: float, integral_limit_N_s: float,
        integral_band_N: float = float("inf"),
        tracking_scales: tuple[float, float] = (1.0, 1.0),
        settle_s: float = 0.0, handover_s: float = 0.0,
        reference_stiffness_N_per_m: float | None = None,
        floor_N: float = 0.0, approach_cap_mps: float = float("inf"),
    ) -> None:
        for name, value in (("k_fp", k_fp), ("k_fd", k_fd), ("force_target_N", force_target_N),
                            ("integral_limit_N_s", integral_limit_N_s),
                            ("settle_s", settle_s), ("handover_s", handover_s),
                            ("floor_N", floor_N)):
            if not (isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if len(tracking_scales) != 2 or not all(isfinite(x) and x >= 1.0
                                                  for x in tracking_scales):
            raise ValueError(f"tracking_scales must be two finite factors >= 1 on (k_fp, k_fd),"
                             f" got {tracking_scales}")
        if reference_stiffness_N_per_m is not None and not (
                isfinite(reference_stiffness_N_per_m) and reference_stiffness_N_per_m > 0.0):
            raise ValueError(f"reference_stiffness_N_per_m must be finite and > 0, got "
                             f"{reference_stiffness_N_per_m}")
        self.landing_k_fp = float(k_fp)  # [(m/s)/N]
        self.landing_k_fd = float(k_fd)  # [(m/s)/(N s)]
        self.force_target_N = float(force_target_N)  # f_d [N]
        self.integral_limit_N_s = float(integral_limit_N_s)  # |f_i| bound [N s]
        self.integral_band_N = float(integral_band_N)  # integrate only while |f_e| <= band [N]
        self.tracking_scales = (float(tracking_scales[0]), float(tracking_scales[1]))
        self.settle_s = float(settle_s)  # [s] settled in the band before the hand-over
        self.handover_s = float(handover_s)  # [s] blend from landing to tracking gains
        self.reference_stiffness_N_per_m = reference_stiffness_N_per_m  # k_ref [N/m]
        self.floor_N = float(floor_N)  # tracking: below this reading v_f is capped [N]
        if not approach_cap_mps > 0.0:
            raise ValueError(f"approach_cap_mps must be > 0, got {approach_cap_mps}")
        self.approach_cap_mps = float(approach_cap_mps)  # cap on v_f toward the surface [m/s]
        self.reset()

    @classmethod
    def from_gains(cls, gains: ControllerGains, force_target_N: float,
                   reference_stiffness_N_per_m: float | None) -> ImpedanceForceControl:
        """The loop with every setting from ``gains`` (k_ref: the stiffness its tracking
        scales were tuned at, the tool's pad; None: no stiffness factor)."""
        g = gains
        return cls(g.k_fp, g.k_fd, force_target_N, g.force_integral_limit_N_s,
                   g.force_integral_band_N, (g.tracking_k_fp_scale, g.tracking_k_fd_scale),
                   g.tracking_settle_s, g.tracking_handover_s, reference_stiffness_N_per_m,
                   g.tracking_floor_fraction * force_target_N, g.landing_speed_max_mps)

    def reset(self) -> None:
        self.force_integral_N_s = 0.0  # f_i [N s]
        self._settled_s = 0.0  # time in contact within the band [s]
        self.tracking_share = 0.0  # 0: landing gains, 1: tracking gains
        self._onset_distance_m: float | None = None  # d_0 [m] of this contact
        self.contact_stiffness_N_per_m: float | None = None  # k_c measured at touch-down
        self.stiffness_factor = 1.0  # min(1, k_ref / k_c) on the tracking scales
        self._highpass = (0.0, 0.0, 0.0)  # last reading, outputs of the two high-pass stages
        self.ringing_mean_square_N2 = 0.0  # of the high-passed reading, while tracking [N²]

    def _factor(self, tracking_scale: float) -> float:
        target = max(1.0, tracking_scale * self.stiffness_factor)
        return 1.0 + (target - 1.0) * self.tracking_share

    @property
    def k_fp(self) -> float:
        """k_fp now [(m/s)/N]: the landing gain, × ``tracking_scales[0]`` once tracking."""
        return self.landing_k_fp * self._factor(self.tracking_scales[0])

    @property
    def k_fd(self) -> float:
        """k_fd now [(m/s)/(N s)]: the landing gain, × ``tracking_scales[1]`` once tracking."""
        return self.landing_k_fd * self._factor(self.tracking_scales[1])

    def velocity(self, normal_force_N: float) -> float:
        """v_f [m/s] (+ into the surface) for f_c [N] at the current f_i (eq. 33)."""
        return (-self.k_fp * (normal_force_N - self.force_target_N)
                - self.k_fd * self.force_integral_N_s)

    def update(self, normal_force_N: float, integrate: bool, dt: float,
               normal_distance_m: float = float("nan")) -> float:
        """v_f [m/s] for f_c [N], then f_i += f_e dt [s] if ``integrate`` (in contact), and
        the contact phase advanced (class docstring); ``normal_distance_m``: d [m], needed
        only with a reference stiffness."""
        if not isfinite(normal_force_N):
            raise ValueError(f"normal_force_N must be finite, got {normal_force_N}")
        if integrate and self.reference_stiffness_N_per_m is not None \
                and not isfinite(normal_distance_m):
            raise ValueError("a reference stiffness needs a finite normal_distance_m in "
                             f"contact, got {normal_distance_m}")
        error = normal_force_N - self.force_target_N
        self._schedule(integrate, abs(error) <= self.integral_band_N, dt, normal_force_N,
                       normal_distance_m)
        v_f = self.velocity(normal_force_N)
        if self.tracking_share > 0.0 and normal_force_N < self.floor_N:
            # a reading this low may lag a tool already off the part: the stiff loop's push
            # toward the surface is capped as the landing law's is
            v_f = min(v_f, self.approach_cap_mps)
        # The band keeps the integrator out of the build-up from 0 N; once tracking, a force
        # pushed out of the band (a disturbance at a constant normal speed, which P alone
        # leaves at v / k_fp) is what the integral is there to remove.
        if integrate and (abs(error) <= self.integral_band_N or self.tracking_share > 0.0):
            lim = self.integral_limit_N_s
            f_i = self.force_integral_N_s + error * dt
            self.force_integral_N_s = min(max(f_i, -lim), lim)
        return v_f

    def _schedule(self, in_contact: bool, in_band: bool, dt: float, normal_force_N: float,
                  normal_distance_m: float) -> None:
        if self.tracking_scales == (1.0, 1.0):
            return
        before = self._factor(self.tracking_scales[1])
        if not in_contact:
            self._settled_s, self.tracking_share = 0.0, 0.0
            self._onset_distance_m = None
        else:
            if self._onset_distance_m is None:
                self._onset_distance_m = normal_distance_m
            self._settled_s = self._settled_s + dt if in_band or self.tracking_share > 0.0 \
                else 0.0
            if self._settled_s >= self.settle_s:
                if self.tracking_share == 0.0:  # the hand-over starts
                    self.stiffness_factor = 1.0
                    self._measure_stiffness(normal_force_N, normal_distance_m)
                    self._highpass = (normal_force_N, 0.0, 0.0)
                    self.ringing_mean_square_N2 = 0.0
                step = 1.0 if self.handover_s == 0.0 else dt / self.handover_s
                self.tracking_share = min(1.0, self.tracking_share + step)
                self._supervise(normal_force_N, dt)
        # bumpless: k_fd f_i, the integral's share of v_f, is continuous
        self.force_integral_N_s *= before / self._factor(self.tracking_scales[1])

    def _supervise(self, normal_force_N: float, dt: float) -> None:
        """Halve the tracking scales' factor when the reading rings near the stiff loop's
        crossover: power of the reading above ``RINGING_HZ`` (two first-order high-pass
        stages, so the ramps of a stiffness change pass as a constant) averaged over
        ``RINGING_WINDOW_S``, above ``RINGING_RMS_N`` squared."""
        a = 1.0 / (1.0 + 2.0 * pi * RINGING_HZ * dt)  # discrete first-order high-pass
        reading, y1, y2 = self._highpass
        y1_new = a * (y1 + normal_force_N - reading)
        y2 = a * (y2 + y1_new - y1)  # the second stage's input is the first's output
        self._highpass = (normal_force_N, y1_new, y2)
        w = dt / RINGING_WINDOW_S
        self.ringing_mean_square_N2 += w * (y2 * y2 - self.ringing_mean_square_N2)
        if self.ringing_mean_square_N2 > RINGING_RMS_N ** 2:
            self.stiffness_factor *= 0.5
            self.ringing_mean_square_N2 = 0.0

    def _measure_stiffness(self, normal_force_N: float, normal_distance_m: float) -> None:
        """k_c ≈ f_c / (d_0 - d) at the hand-over, and the factor on the tracking scales."""
        k_ref = self.reference_stiffness_N_per_m
        if k_ref is None:
            return
        onset = self._onset_distance_m
        depth = onset - normal_distance_m if onset is not None else 0.0
        if depth <= 0.0 or normal_force_N <= 0.0:
            # no measurable compression (contact began already pressed): the most cautious
            # assumption, the landing gains
            self.contact_stiffness_N_per_m, self.stiffness_factor = float("inf"), 0.0
            return
        self.contact_stiffness_N_per_m = normal_force_N / depth
        self.stiffness_factor = min(1.0, k_ref / self.contact_stiffness_N_per_m)
