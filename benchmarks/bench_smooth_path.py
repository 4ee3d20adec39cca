"""The optimizer's own Cartesian path before and after (docs/paper.md §2, "Why the optimal path
has corners"): v_d, curvature, solve time and the controllers' tracking on it.

    python benchmarks/bench_smooth_path.py [--robots ur10 ur5] [--json results.json]
        [--figure docs/img/optimizer_path_ur10.png]

For each robot's blade weave, three planner settings: the unbounded problem (stage lengths free,
the plan shipped before), the stage length of eq. 7 alone, and eq. 7 with the default
``CurvatureBound`` (the shipped plans: ``planned_task.shipped_planner_options``). Each plan's
path is Algorithm 1 on its dense samples at its v_d (``task="planned"``); the reference
controller and the naive controller follow it for one nominal episode. Curvature |P̄''| / v_d² of
the path [1/m] over its whole length; the waypoint curve's is printed for scale.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from baselines.evaluation import evaluate_episodes
from baselines.policies import naive_policy, reference_policy
from planners.robot import load_robot
from planners.trajectory.collocation import CurvatureBound
from surface_finish_env.planned_task import plan_weave_task
from surface_finish_env.scenarios import make_scenario_env

VARIANTS = {
    "unbounded": {"stage_length": False, "curvature_bound": None},
    "eq. 7": {"stage_length": True, "curvature_bound": None},
    "eq. 7 + curvature": {"stage_length": True, "curvature_bound": CurvatureBound()},
}


def path_curvature(path, samples: int = 40000) -> np.ndarray:
    """|d²P̄/ds̄²| / v_d² [1/m] at ``samples`` equally spaced s̄."""
    s = np.linspace(0.0, path.duration_s, samples)
    return np.linalg.norm(path.tangent_derivative(s), axis=1) / path.speed_mps**2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", nargs="+", default=["ur10", "ur5"])
    parser.add_argument("--json", default=None)
    parser.add_argument("--figure", default=None,
                        help="PNG of the first robot's path curvature along the path")
    args = parser.parse_args()
    results, curves = {}, {}
    print(f"{'robot':5s} {'planner':18s} {'v_d':>7s} {'T_f':>6s} {'iter':>5s} {'solves':>6s} "
          f"{'wall s':>7s} {'k max':>7s} {'k p95':>6s} | {'policy':9s} {'force N':>8s} "
          f"{'path mm':>8s} {'speed %':>8s} {'done':>5s}")
    for name in args.robots:
        robot = load_robot(name)
        for label, options in VARIANTS.items():
            t0 = time.perf_counter()
            data, trajectory = plan_weave_task(robot, **options)
            wall = time.perf_counter() - t0
            task = data.task("trajectory")
            kappa = path_curvature(task.path)
            if name == args.robots[0]:
                curves[label] = task.path
            row = {"speed_mps": data.speed_mps, "duration_s": data.duration_s,
                   "iterations": trajectory.stats.iterations, "solves": trajectory.stats.solves,
                   "wall_s": wall, "curvature_max_per_m": float(kappa.max()),
                   "curvature_p95_per_m": float(np.percentile(kappa, 95))}
            env = make_scenario_env("nominal", robot=name, task=task)
            for policy, make in (("reference", reference_policy), ("naive", naive_policy)):
                m = evaluate_episodes(env, make(env), 1, seed=0).metrics
                row[policy] = {k: m[k] for k in ("force_rmse_N", "path_rmse_m",
                                                  "speed_rmse_rel", "completion_rate")}
                print(f"{name:5s} {label:18s} {data.speed_mps:7.4f} {data.duration_s:6.3f} "
                      f"{trajectory.stats.iterations:5d} {trajectory.stats.solves:6d} "
                      f"{wall:7.1f} {kappa.max():7.1f} {np.percentile(kappa, 95):6.1f} | "
                      f"{policy:9s} {m['force_rmse_N']:8.3f} {1e3 * m['path_rmse_m']:8.3f} "
                      f"{100 * m['speed_rmse_rel']:8.2f} {m['completion_rate']:5.2f}")
            env.close()
            results[f"{name}/{label}"] = row
        curve = data.task("waypoint-curve").path
        kappa = path_curvature(curve)
        print(f"{name:5s} waypoint curve (task=\"planned-waypoint-curve\"): curvature max "
              f"{kappa.max():.1f} 1/m")
        row = {"speed_mps": data.speed_mps, "curvature_max_per_m": float(kappa.max()),
               "curvature_p95_per_m": float(np.percentile(kappa, 95))}
        env = make_scenario_env("nominal", robot=name, task=data.task("waypoint-curve"))
        for policy, make in (("reference", reference_policy), ("naive", naive_policy)):
            m = evaluate_episodes(env, make(env), 1, seed=0).metrics
            row[policy] = {k: m[k] for k in ("force_rmse_N", "path_rmse_m", "speed_rmse_rel",
                                              "completion_rate")}
            print(f"{name:5s} {'waypoint curve':18s} {policy:9s} {m['force_rmse_N']:8.3f} "
                  f"{1e3 * m['path_rmse_m']:8.3f} {100 * m['speed_rmse_rel']:8.2f} "
                  f"{m['completion_rate']:5.2f}")
        env.close()
        results[f"{name}/waypoint curve"] = row
        if name == args.robots[0]:
            curves["waypoint curve"] = curve
    if args.figure:
        save_figure(curves, args.robots[0], args.figure)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


def save_figure(paths: dict, robot_name: str, file: str) -> None:
    """Curvature [1/m] along the arc length [m] of each path, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.6))
    for label, path in paths.items():
        s = np.linspace(0.0, path.duration_s, 40000)
        ax.semilogy(s * path.speed_mps, np.maximum(path_curvature(path), 1e-2), lw=0.8,
                    label=label)
    ax.set_xlabel("arc length [m]")
    ax.set_ylabel("path curvature [1/m]")
    ax.set_title(f"{robot_name} blade plan: the optimizer's Cartesian path (task=\"planned\")")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=120)


if __name__ == "__main__":
    main()
