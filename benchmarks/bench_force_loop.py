"""The force loop's stability margin and tracking against its gain scale and the pad stiffness.

    python benchmarks/bench_force_loop.py [--robot ur10] [--stiffness 4000 8000] \
        [--scales 1 2 3 4 6] [--episodes 1] [--lag-steps 0 1]

(a) Model: eq. 33's PI (k_fp, k_fd scaled together) at the control period T on the plant from
the commanded normal velocity to the filtered force: the joint servo (critically damped at
``SERVO_BANDWIDTH_RAD_S``, position target integrated from the command), the pad's stiffness
k_c, and the sensor's 70 Hz second-order Butterworth, discretized with a zero-order hold;
``--lag-steps`` more control periods of sensor lag. Printed: the gain margin (the scale at
which the loop goes unstable, relative to the scale of the row), the phase margin and the
crossover. (b) Simulation: the nominal scenario with the pad at each stiffness, the
reference policy with its force gains scaled (one set of gains, the paper's loop), seeds 0..:
force RMSE (filtered, raw), force max and completion.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
from scipy import signal

from planners.controller import ControllerGains
from surface_finish_env.config import SetupConfig
from surface_finish_env.mjcf import SERVO_BANDWIDTH_RAD_S

FILTER_HZ = 70.0  # the sensor's Butterworth cut-off (the paper's)


def loop_margins(k_c: float, k_fp: float, k_fd: float, period_s: float,
                 lag_steps: int = 0) -> tuple[float, float, float]:
    """(gain margin [-], phase margin [deg], crossover [rad/s]) of the sampled loop."""
    w, wf = SERVO_BANDWIDTH_RAD_S, 2.0 * np.pi * FILTER_HZ
    num = [k_c * w**2 * wf**2]
    den = np.polymul(np.polymul([1.0, 0.0], [1.0, 2.0 * w, w**2]),
                     [1.0, np.sqrt(2.0) * wf, wf**2])
    num_d, den_d, _ = signal.cont2discrete((num, den), period_s, method="zoh")
    z = np.exp(1j * np.linspace(1e-4, np.pi, 200_000))
    loop = ((k_fp + k_fd * period_s / (z - 1.0)) * np.polyval(np.squeeze(num_d), z)
            / np.polyval(den_d, z) * z ** (-lag_steps))
    phase = np.unwrap(np.angle(loop))
    cross_180 = np.where(np.diff(np.sign(phase + np.pi)))[0]
    cross_1 = np.where(np.diff(np.sign(np.abs(loop) - 1.0)))[0]
    gain_margin = 1.0 / abs(loop[cross_180[0]]) if cross_180.size else np.inf
    phase_margin = np.degrees(np.pi + phase[cross_1[0]]) if cross_1.size else np.nan
    crossover = np.angle(z[cross_1[0]]) / period_s if cross_1.size else np.nan
    return float(gain_margin), float(phase_margin), float(crossover)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="ur10")
    p.add_argument("--stiffness", type=float, nargs="+", default=[4000.0, 8000.0])
    p.add_argument("--scales", type=float, nargs="+", default=[1, 2, 3, 4, 6])
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--lag-steps", type=int, nargs="+", default=[0, 1])
    p.add_argument("--model-only", action="store_true")
    args = p.parse_args()
    g = ControllerGains.paper()
    period = 1.0 / SetupConfig().control_rate_hz
    print("model: gain margin / phase margin [deg] / crossover [rad/s] at scale 1")
    for k_c in args.stiffness:
        for lag in args.lag_steps:
            gm, pm, wc = loop_margins(k_c, g.k_fp, g.k_fd, period, lag)
            print(f"  k_c {k_c:6.0f} N/m, lag {lag} step(s): GM {gm:.2f}, PM {pm:.1f}, "
                  f"crossover {wc:.1f}")
    if args.model_only:
        return
    from baselines.evaluation import evaluate_episodes
    from baselines.policies import reference_policy
    from surface_finish_env.scenarios import make_scenario_env

    print(f"simulation: nominal, {args.robot}, {args.episodes} episode(s), seeds 0..")
    for k_c in args.stiffness:
        env = make_scenario_env("nominal", robot=args.robot,
                                pad_stiffness_range_N_per_m=(k_c, k_c))
        for scale in args.scales:
            gains = replace(g, k_fp=g.k_fp * scale, k_fd=g.k_fd * scale)
            m = evaluate_episodes(env, reference_policy(env, gains), args.episodes, 0).metrics
            print(f"  k_c {k_c:6.0f} N/m, gains x{scale:g}: force RMSE {m['force_rmse_N']:.3f} N"
                  f" (raw {m['force_rmse_raw_N']:.3f}), max {m['force_max_N']:.2f} N, "
                  f"completion {m['completion_rate']:.2f}")
        env.close()


if __name__ == "__main__":
    main()
