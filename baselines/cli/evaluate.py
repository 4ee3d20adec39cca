"""``surface-finish evaluate``: score a policy on a scenario and write METRICS.json."""

from __future__ import annotations

import argparse

from baselines.cli.common import check_seed, choices_text, fail, positive_int


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from baselines.policy_loading import POLICY_KINDS
    from planners.robot import ROBOT_URDFS
    from surface_finish_env.env import RENDER_CAMERAS
    from surface_finish_env.scenarios import SCENARIOS

    p = subparsers.add_parser("evaluate", help="score a policy on a scenario")
    p.add_argument("--policy", default="reference",
                   help=f"{choices_text(POLICY_KINDS)} (default: reference; paper-two-angle: the "
                        "reference without the tool-axis hold; residual:DIR: a trained agent)")
    p.add_argument("--scenario", default="nominal", choices=sorted(SCENARIOS),
                   help="default: nominal")
    p.add_argument("--robot", default=None, choices=sorted(ROBOT_URDFS),
                   help="default: the saved agent's for residual:DIR, else ur10 (a robot that "
                        "contradicts a saved agent is refused)")
    p.add_argument("--episodes", type=int, default=3,
                   help="episodes, run on seeds SEED ... SEED+N-1 (default: 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (default: 0)")
    p.add_argument("--json", default=None,
                   help="write the averaged metrics here (strict JSON: a metric with no "
                        "defined value is null, with the reason under null_reasons)")
    p.add_argument("--plots", default=None, help="write figures of the first episode here")
    p.add_argument("--video", default=None,
                   help="write the first episode as a video: FILE.mp4 or FILE.gif")
    p.add_argument("--camera", default="overview", choices=RENDER_CAMERAS,
                   help="camera of the video (default: overview, the arm and the part)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="local processes to spread the episodes over (default: 1, serial); "
                        "each builds its own env and policy, the results are merged in seed "
                        "order: the metrics are the serial run's; the first episode (video, "
                        "plots) runs in this process")
    p.add_argument("--address", default=None,
                   help="run the --workers as Ray actors (pip install -e '.[scale]'): local "
                        "(a Ray started here), auto, HOST:PORT or ray://HOST:PORT (default: "
                        "local processes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from baselines.agent_files import PolicyLoadError
    from baselines.files import OutputPathError, check_output_dir, check_output_path
    from baselines.video import (
        VIDEO_FPS,
        RenderingUnavailableError,
        check_video_path,
        ensure_headless_gl,
    )

    try:
        if args.episodes < 1:
            raise ValueError("--episodes must be >= 1")
        check_seed(args.seed, "--seed")
        if args.address is not None:
            from baselines.ray_cluster import check_address, check_ray

            check_ray()
            check_address(args.address)
        if args.json:
            check_output_path(args.json, (".json",), what="--json")
        if args.plots:
            check_output_dir(args.plots, what="--plots")
        if args.video:
            check_video_path(args.video)
            ensure_headless_gl()
        from baselines.policy_loading import load_policy

        env, policy = load_policy(
            args.policy, args.scenario, robot=args.robot,
            render_mode="rgb_array" if args.video else None, camera_name=args.camera)
    except (PolicyLoadError, OutputPathError, RenderingUnavailableError, ValueError,
            ImportError) as exc:  # ImportError: the scale extra (Ray) is missing
        return fail("evaluate", exc)
    try:
        return _evaluate(args, env, policy, VIDEO_FPS)
    except OutputPathError as exc:  # a write that failed after the checks (a full disk)
        return fail("evaluate", exc)


def _evaluate(args: argparse.Namespace, env, policy, fps: float) -> int:
    from baselines.evaluation import evaluate_episodes
    from baselines.files import write_json
    from baselines.metrics import null_reasons
    from baselines.plots import save_plots
    from baselines.video import save_video

    every = max(1, round(1.0 / (env.dt * fps))) if args.video else 0
    workers = min(args.workers, args.episodes)
    if workers > 1 or args.address is not None:
        import functools

        from baselines.evaluation import evaluate_episodes_parallel
        from baselines.policy_loading import load_policy

        factory = functools.partial(load_policy, args.policy, args.scenario, robot=args.robot)
        if args.address is not None:
            from baselines.evaluation import evaluate_episodes_ray

            result = evaluate_episodes_ray(
                factory, args.episodes, args.seed, workers,
                address=None if args.address == "local" else args.address,
                first_episode=(env, policy), record_frames_every=every)
        else:
            result = evaluate_episodes_parallel(
                factory, args.episodes, args.seed, workers, progress=not args.no_progress,
                first_episode=(env, policy), record_frames_every=every)
    else:
        result = evaluate_episodes(env, policy, args.episodes, args.seed,
                                   progress=not args.no_progress, record_frames_every=every)
    print_metrics(result.metrics, title=f"{args.policy} on {args.scenario} ({env.robot.name}, "
                                        f"seeds {args.seed}-{args.seed + args.episodes - 1})")
    if args.json:
        reasons = null_reasons(result.metrics)
        write_json(args.json, {**result.metrics, **({"null_reasons": reasons} if reasons else {})})
        print(f"  wrote {args.json}")
    if args.plots:
        for f in save_plots(result, env.task.path, args.plots, title=args.scenario):
            print(f"  wrote {f}")
    if args.video:
        print(f"  wrote {save_video(result.frames, args.video, fps)}")
    env.close()
    return 0


def print_metrics(metrics: dict, title: str) -> None:
    units = {"_N": "N", "_m": "m", "_mps": "m/s", "_rad": "rad", "_rel": "", "_cov": "",
             "_per_s": "1/s"}
    print(title)
    for key, value in metrics.items():
        unit = next((u for suffix, u in units.items() if key.endswith(suffix)), "")
        print(f"  {key:28s} {value:12.5g} {unit}")
