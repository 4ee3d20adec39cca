"""``surface-finish evaluate``: score a policy on a scenario and write METRICS.json."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("evaluate", help="score a policy on a scenario")
    p.add_argument("--policy", default="reference",
                   help="reference | paper-two-angle (no tool-axis hold) | naive | residual:DIR "
                        "(a trained residual agent)")
    p.add_argument("--scenario", default="nominal",
                   help="nominal | registration | recontact | randomized")
    p.add_argument("--robot", default="ur10", choices=["ur10", "ur5"])
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="write the averaged metrics to this file")
    p.add_argument("--plots", default=None, help="write figures of the first episode here")
    p.add_argument("--video", default=None, help="write a GIF of the first episode")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from baselines.evaluation import evaluate_episodes
    from baselines.plots import save_gif, save_plots
    from baselines.policy_loading import PolicyLoadError, load_policy

    if args.episodes < 1:
        print("surface-finish evaluate: --episodes must be >= 1", file=sys.stderr)
        return 2
    try:
        env, policy, action_hook = load_policy(
            args.policy, args.scenario, robot=args.robot,
            render_mode="rgb_array" if args.video else None)
    except (PolicyLoadError, ValueError) as exc:
        print(f"surface-finish evaluate: {exc}", file=sys.stderr)
        return 2
    every = max(1, round(1.0 / (env.dt * 25))) if args.video else 0  # 25 frames/s
    result = evaluate_episodes(env, policy, args.episodes, args.seed,
                             progress=not args.no_progress, record_frames_every=every,
                             action_hook=action_hook)
    print_metrics(result.metrics, title=f"{args.policy} on {args.scenario}")
    if args.json:
        Path(args.json).write_text(json.dumps(result.metrics, indent=2) + "\n")
    if args.plots:
        for f in save_plots(result, env.task.path, args.plots, title=args.scenario):
            print(f"  wrote {f}")
    if args.video:
        print(f"  wrote {save_gif(result.frames, args.video, fps=25)}")
    env.close()
    return 0


def print_metrics(metrics: dict, title: str) -> None:
    units = {"_N": "N", "_m": "m", "_mps": "m/s", "_rad": "rad", "_rel": "", "_cov": "",
             "_per_s": "1/s"}
    print(title)
    for key, value in metrics.items():
        unit = next((u for suffix, u in units.items() if key.endswith(suffix)), "")
        print(f"  {key:28s} {value:12.5g} {unit}")
