"""``surface-finish demo``: the whole pipeline on the blade task, end to end.

waypoints → time-optimal plan (v_d, solve time) → arc-length path → the paper's controller in
the simulated task → a table of metrics and the figures.
"""

from __future__ import annotations

import argparse
import time

from baselines.cli.common import fail


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from planners.programs import DEFAULT_WAYPOINT_COUNT
    from planners.robot import ROBOT_URDFS
    from surface_finish_env.scenarios import SCENARIOS

    p = subparsers.add_parser("demo", help="plan the blade task and run the reference policy",
                              description=__doc__,
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--robot", default="ur10", choices=sorted(ROBOT_URDFS), help="arm model")
    p.add_argument("--count", type=int, default=DEFAULT_WAYPOINT_COUNT,
                   help="number of waypoints")
    p.add_argument("--scenario", default="nominal", choices=sorted(SCENARIOS),
                   help="env scenario (surface_finish_env.scenarios)")
    p.add_argument("--episodes", type=int, default=1, help="episodes, seeds 0 ... N-1")
    p.add_argument("--out", default="demo_output", help="folder for the figures and metrics")
    p.add_argument("--video", default=None, help="also write a video of the run: FILE.mp4 or "
                                                 "FILE.gif (needs a display or EGL)")
    p.set_defaults(func=run)


def _print_progress(line: str) -> None:
    print(f"      {line}", flush=True)


def run(args: argparse.Namespace) -> int:
    from baselines.cli.evaluate import print_metrics
    from baselines.evaluation import evaluate_episodes
    from baselines.files import OutputPathError, check_output_dir, write_json
    from baselines.plots import save_plots
    from baselines.policies import naive_policy, reference_policy
    from baselines.video import (
        VIDEO_FPS,
        RenderingUnavailableError,
        check_video_path,
        ensure_headless_gl,
        save_video,
    )
    from planners.errors import PlanningError
    from planners.robot import load_robot
    from surface_finish_env.planned_task import plan_weave_task, shipped_planner_options
    from surface_finish_env.scenarios import make_scenario_env

    try:
        if args.count < 2 or args.episodes < 1:
            raise ValueError("--count must be >= 2 and --episodes >= 1")
        out = check_output_dir(args.out, what="--out")
        if args.video:
            check_video_path(args.video)
            ensure_headless_gl()
        robot = load_robot(args.robot)
        print(f"[1/3] {args.count} waypoints on the blade, time-optimal plan for "
              f"{args.robot} ...")
        t0 = time.perf_counter()
        # as the shipped plans: eq. 7 and the curvature bound, so the task follows the
        # optimizer's own Cartesian path (the paper's pipeline)
        data, trajectory = plan_weave_task(robot, count=args.count, progress=_print_progress,
                                           **shipped_planner_options())
    except (OutputPathError, RenderingUnavailableError, PlanningError, ValueError) as exc:
        return fail("demo", exc)
    stats = trajectory.stats
    print(f"      v_d = {data.speed_mps:.4f} m/s, trajectory {data.duration_s:.3f} s; "
          f"IPOPT {stats.status} in {stats.iterations} iterations, build {stats.build_time_s:.1f}"
          f" s + solve {stats.solve_time_s:.1f} s (wall {time.perf_counter() - t0:.1f} s); "
          f"path within {trajectory.max_path_deviation_m * 1e3:.2f} mm of the waypoint curve")
    task = data.task()
    print(f"[2/3] path ({data.default_path_source} source) {task.path.length_m:.3f} m at v_d; "
          f"running the reference controller on "
          f"'{args.scenario}' ...")
    env = make_scenario_env(args.scenario, robot=args.robot, task=task,
                            render_mode="rgb_array" if args.video else None)
    every = max(1, round(1.0 / (env.dt * VIDEO_FPS))) if args.video else 0
    result = evaluate_episodes(env, reference_policy(env), args.episodes, seed=0,
                               record_frames_every=every)
    naive = evaluate_episodes(env, naive_policy(env), args.episodes, seed=0)
    print_metrics(result.metrics, title="[3/3] reference (converging path + impedance)")
    keys = ("completion_rate", "force_rmse_N", "path_rmse_m", "speed_rmse_rel",
            "tool_axis_error_rad", "removal_uniformity_cov")
    print("  naive controller: " + ", ".join(f"{k} {naive.metrics[k]:.4g}" for k in keys))
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "metrics.json",
               {"reference": result.metrics, "naive": naive.metrics, "speed_mps": data.speed_mps,
                "plan_solve_time_s": stats.solve_time_s})
    for f in save_plots(result, task.path, out, title=f"{args.robot} {args.scenario}"):
        print(f"  wrote {f}")
    if args.video:
        print(f"  wrote {save_video(result.frames, args.video, VIDEO_FPS)}")
    return 0
