"""The reference controller and the naive baseline on every scenario (issue targets).

    python benchmarks/bench_controller.py [--episodes 5] [--json results.json]

Equivalent to ``surface-finish evaluate --policy P --scenario S --episodes N --seed 0`` for
each pair; prints one table.
"""

from __future__ import annotations

import argparse
import json

from baselines.evaluation import evaluate_episodes
from baselines.policies import naive_policy, reference_policy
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
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
