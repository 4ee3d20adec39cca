"""The tuned force loop on the stiffest pad the scenarios draw: no instability over many episodes.

    python benchmarks/bench_stiffest_pad.py [--robot ur10] [--episodes 50] [--stiffness 8000]

The ``variable`` scenario with its pad stiffness fixed at ``--stiffness`` (its other draws as
they are: sensor lag 0-20 ms, soft regions, bias, noise, friction, registration), seeds
2000.. (used for nothing else), the reference policy with the robot's tuned loop
(``ControllerGains.tuned``) and with the paper's loop. An unstable loop shows as a lost
completion, a force that grows far past the target, or force-error power that moves above
the loop's bandwidth; per-episode figures: completion, force RMSE, force max, and the share
of the in-contact force error's power above ``HIGH_BAND_HZ``.
"""

from __future__ import annotations

import argparse

import numpy as np

from baselines.evaluation import evaluate_episodes
from baselines.policies import reference_policy
from planners.controller import ControllerGains
from surface_finish_env.scenarios import make_scenario_env

HIGH_BAND_HZ = 8.0


def high_band_share(log) -> float:
    """Share of the in-contact filtered force error's power above ``HIGH_BAND_HZ``."""
    contact = np.asarray(log.in_contact, dtype=bool)
    e = np.asarray(log.filtered_normal_force_N)[contact] - log.force_target_N
    power = np.abs(np.fft.rfft(e - e.mean())) ** 2
    freq = np.fft.rfftfreq(e.size, log.dt)
    return float(power[freq > HIGH_BAND_HZ].sum() / power.sum())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="ur10")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--stiffness", type=float, default=8000.0)
    args = p.parse_args()
    env = make_scenario_env("variable", robot=args.robot,
                            pad_stiffness_range_N_per_m=(args.stiffness, args.stiffness))
    for label, gains in (("paper", ControllerGains.paper()),
                        ("tuned", ControllerGains.tuned(args.robot))):
        r = evaluate_episodes(env, reference_policy(env, gains), args.episodes, 2000)
        share = [high_band_share(log) for log in r.logs]
        rmse = [m["force_rmse_N"] for m in r.per_episode]
        fmax = [m["force_max_N"] for m in r.per_episode]
        done = [m["completion_rate"] for m in r.per_episode]
        print(f"{label}: {args.episodes} episodes, k_c {args.stiffness:.0f} N/m: completion "
              f"{np.mean(done):.2f} (min {min(done):.0f}), force RMSE {np.mean(rmse):.3f} N "
              f"(worst {max(rmse):.3f}), force max {max(fmax):.1f} N, power above "
              f"{HIGH_BAND_HZ:g} Hz {np.mean(share):.2f} (worst {max(share):.2f}), touch-down "
              f"{r.metrics['impact_normal_velocity_mps'] * 1e3:.1f} mm/s", flush=True)


if __name__ == "__main__":
    main()
