"""The reference controller and the naive controller on every scenario (issue targets).

    python benchmarks/bench_controller.py [--episodes 5] [--json results.json]

Equivalent to ``surface-finish evaluate --policy P --scenario S --episodes N --seed 0`` for
each pair; prints one table, then the time of one controller call (``command``: projection,
converging path, orientation and force laws, joint-velocity synthesis) on the default task,
best of ``--repeats`` runs of 2000 calls (target: <= 100 µs, well inside the 8 ms period).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from baselines.evaluation import evaluate_episodes
from baselines.policies import naive_policy, reference_policy
from planners.controller import NaiveController, PathFollowingController
from surface_finish_env.scenarios import make_scenario_env

COLUMNS = ("completion_rate", "force_rmse_N", "force_max_N", "path_rmse_m", "speed_rmse_rel",
           "tool_axis_error_rad", "impact_normal_velocity_mps", "removal_uniformity_cov",
           "steps_per_s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--scenarios", nargs="+",
                        default=["nominal", "registration", "recontact", "randomized"])
    parser.add_argument("--json", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    results = {}
    print(f"{'scenario':13s} {'policy':9s} " + " ".join(f"{c[:14]:>14s}" for c in COLUMNS))
    for scenario in args.scenarios:
        env = make_scenario_env(scenario)
        policies = (("reference", reference_policy),
                    ("two-angle", lambda e: reference_policy(e, hold_tool_axis=False)),
                    ("naive", naive_policy))
        for name, make in policies:
            metrics = evaluate_episodes(env, make(env), args.episodes, seed=0).metrics
            results[f"{scenario}/{name}"] = metrics
            print(f"{scenario:13s} {name:9s} " + " ".join(f"{metrics[c]:14.4g}" for c in COLUMNS))
    env = make_scenario_env("nominal")
    for cls in (PathFollowingController, NaiveController):
        seconds = per_call_time(cls(env.robot, env.task.path), env.task.q_start,
                                env.force_target_N, env.dt, repeats=args.repeats)
        results[f"per_call_s/{cls.__name__}"] = seconds
        print(f"{cls.__name__:24s} {1e6 * seconds:8.1f} µs per command (best of {args.repeats})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


def per_call_time(controller, q: np.ndarray, force_N: float, dt: float, calls: int = 2000,
                  repeats: int = 3) -> float:
    """Best mean wall time [s] of ``controller.command`` in contact at ``q``."""
    controller.reset(q)
    controller.command(q, force_N, True, dt)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            controller.command(q, force_N, True, dt)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


if __name__ == "__main__":
    main()
