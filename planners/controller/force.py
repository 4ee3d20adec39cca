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

from math import isfinite


class ImpedanceForceControl:
    """Eq. 33 with a conditionally integrated, clamped f_i, and its gains scheduled by the
    contact phase (``tracking_gain_scale``; 1: the paper's one set of gains).

    Landing and touch-down run on (k_fp, k_fd): the soft loop whose build-up from 0 N is
    monotone. Once the contact has settled (in contact and |f_e| within the integral band for
    ``settle_s``), both gains rise to ``tracking_gain_scale`` × theirs over ``handover_s``: the
    stiff loop that tracks. The hand-over is bumpless: where k_fd changes, f_i is rescaled so
    that the integral's share of v_f, k_fd f_i, is continuous, and the proportional share
    changes with f_e inside the band. Losing contact returns to the landing gains, so every
    touch-down is soft.
    """

    def __init__(
        self, k_fp: float, k_fd: float, force_target_N: float, integral_limit_N_s: float,
        integral_band_N: float = float("inf"), tracking_gain_scale: float = 1.0,
        settle_s: float = 0.0, handover_s: float = 0.0,
    ) -> None:
        for name, value in (("k_fp", k_fp), ("k_fd", k_fd), ("force_target_N", force_target_N),
                            ("integral_limit_N_s", integral_limit_N_s),
                            ("settle_s", settle_s), ("handover_s", handover_s)):
            if not (isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if not (isfinite(tracking_gain_scale) and tracking_gain_scale >= 1.0):
            raise ValueError(f"tracking_gain_scale must be finite and >= 1, got "
                             f"{tracking_gain_scale}")
        self.landing_k_fp = float(k_fp)  # [(m/s)/N]
        self.landing_k_fd = float(k_fd)  # [(m/s)/(N s)]
        self.force_target_N = float(force_target_N)  # f_d [N]
        self.integral_limit_N_s = float(integral_limit_N_s)  # |f_i| bound [N s]
        self.integral_band_N = float(integral_band_N)  # integrate only while |f_e| <= band [N]
        self.tracking_gain_scale = float(tracking_gain_scale)
        self.settle_s = float(settle_s)  # [s] settled in the band before the hand-over
        self.handover_s = float(handover_s)  # [s] blend from landing to tracking gains
        self.reset()

    def reset(self) -> None:
        self.force_integral_N_s = 0.0  # f_i [N s]
        self._settled_s = 0.0  # time in contact within the band [s]
        self.tracking_share = 0.0  # 0: landing gains, 1: tracking gains

    @property
    def gain_factor(self) -> float:
        """The factor on (k_fp, k_fd) now: 1 landing, ``tracking_gain_scale`` tracking."""
        return 1.0 + (self.tracking_gain_scale - 1.0) * self.tracking_share

    @property
    def k_fp(self) -> float:
        return self.landing_k_fp * self.gain_factor

    @property
    def k_fd(self) -> float:
        return self.landing_k_fd * self.gain_factor

    def velocity(self, normal_force_N: float) -> float:
        """v_f [m/s] (+ into the surface) for f_c [N] at the current f_i (eq. 33)."""
        return (-self.k_fp * (normal_force_N - self.force_target_N)
                - self.k_fd * self.force_integral_N_s)

    def update(self, normal_force_N: float, integrate: bool, dt: float) -> float:
        """v_f [m/s] for f_c [N], then f_i += f_e dt [s] if ``integrate`` (in contact), and
        the contact phase advanced (class docstring)."""
        if not isfinite(normal_force_N):
            raise ValueError(f"normal_force_N must be finite, got {normal_force_N}")
        error = normal_force_N - self.force_target_N
        self._schedule(integrate, abs(error) <= self.integral_band_N, dt)
        v_f = self.velocity(normal_force_N)
        if integrate and abs(error) <= self.integral_band_N:
            lim = self.integral_limit_N_s
            f_i = self.force_integral_N_s + error * dt
            self.force_integral_N_s = min(max(f_i, -lim), lim)
        return v_f

    def _schedule(self, in_contact: bool, in_band: bool, dt: float) -> None:
        if self.tracking_gain_scale == 1.0:
            return
        before = self.gain_factor
        if not in_contact:
            self._settled_s, self.tracking_share = 0.0, 0.0
        else:
            self._settled_s = self._settled_s + dt if in_band or self.tracking_share > 0.0 \
                else 0.0
            if self._settled_s >= self.settle_s:
                step = 1.0 if self.handover_s == 0.0 else dt / self.handover_s
                self.tracking_share = min(1.0, self.tracking_share + step)
        # bumpless: k_fd f_i, the integral's share of v_f, is continuous
        self.force_integral_N_s *= before / self.gain_factor
