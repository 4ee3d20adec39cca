"""Tune the force loop's tracking gains: a grid on training seeds, scored on held-out seeds.

    python benchmarks/tune_force_loop.py [--robot ur10] [--episodes 8] [--held-out 10] \
        [--kfp-scales 4 5 6] [--kfd-scales 4 6 8]

The procedure (docs/paper.md, "The force loop scheduled by contact phase"):

1. Every (k_fp, k_fd) tracking scale of the grid (``ControllerGains.tracking_k_fp_scale``,
   ``tracking_k_fd_scale``, the rest of ``ControllerGains()``) runs the reference policy on
   every scenario, on the training seeds 0 .. episodes - 1.
2. A candidate qualifies when on every scenario its completion is 1.0 and its worst
   touch-down speed is no worse than the paper's loop's (``ControllerGains.paper()``) on the
   same seeds, plus a tolerance of half a millimetre per second.
3. Its score is the mean over scenarios of its force RMSE over the paper's; the lowest wins.
4. The winner and the paper's loop run again on the held-out seeds 1000 .., never used above;
   those are the figures to quote.
5. The winner must also pass the stiffest pad (``benchmarks/bench_stiffest_pad.py``: completion
   1.0 and a mean force RMSE below the paper's loop's there), which the scenarios' draws
   weigh little; otherwise the next best that does. It then goes into
   ``planners.controller.gains.TUNED_TRACKING_SCALES``.
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import replace

from baselines.evaluation import evaluate_episodes
from baselines.policies import reference_policy
from planners.controller import ControllerGains
from surface_finish_env.scenarios import make_scenario_env

SCENARIOS = ("nominal", "registration", "recontact", "randomized", "variable")
HELD_OUT_SEED = 1000
IMPACT_TOLERANCE_MPS = 5e-4


def scenario_metrics(envs: dict, gains: ControllerGains, episodes: int,
                     seed: int) -> dict[str, dict[str, float]]:
    """Per scenario: force RMSE [N], worst touch-down speed [m/s], force max [N],
    completion."""
    out = {}
    for name, env in envs.items():
        m = evaluate_episodes(env, reference_policy(env, gains), episodes, seed).metrics
        out[name] = {k: m[k] for k in ("force_rmse_N", "impact_normal_velocity_mps",
                                       "force_max_N", "completion_rate")}
    return out


def qualifies(candidate: dict, paper: dict) -> bool:
    return all(candidate[s]["completion_rate"] == 1.0
               and candidate[s]["impact_normal_velocity_mps"]
               <= paper[s]["impact_normal_velocity_mps"] + IMPACT_TOLERANCE_MPS
               for s in candidate)


def score(candidate: dict, paper: dict) -> float:
    return sum(candidate[s]["force_rmse_N"] / paper[s]["force_rmse_N"]
               for s in candidate) / len(candidate)


def row(label: str, metrics: dict) -> str:
    cells = [f"{m['force_rmse_N']:.3f} N / {m['impact_normal_velocity_mps'] * 1e3:.1f} mm/s"
             f" / {m['completion_rate']:.2f}" for m in metrics.values()]
    return f"| {label} | " + " | ".join(cells) + " |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="ur10")
    p.add_argument("--episodes", type=int, default=8, help="training episodes per scenario")
    p.add_argument("--held-out", type=int, default=10, help="held-out episodes per scenario")
    p.add_argument("--kfp-scales", type=float, nargs="+", default=[4.0, 5.0, 6.0])
    p.add_argument("--kfd-scales", type=float, nargs="+", default=[4.0, 6.0, 8.0])
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    args = p.parse_args()
    envs = {s: make_scenario_env(s, robot=args.robot) for s in args.scenarios}
    paper = ControllerGains.paper()
    base = ControllerGains()
    train_paper = scenario_metrics(envs, paper, args.episodes, 0)
    print(f"training seeds 0..{args.episodes - 1}, {args.robot}: force RMSE / worst "
          "touch-down / completion per scenario; score = mean RMSE over the paper's")
    print("| gains | " + " | ".join(args.scenarios) + " | score |")
    print(row("paper", train_paper)[:-1] + "| 1.000 |", flush=True)
    best, best_score = None, float("inf")
    for a, b in itertools.product(args.kfp_scales, args.kfd_scales):
        gains = replace(base, tracking_k_fp_scale=a, tracking_k_fd_scale=b)
        m = scenario_metrics(envs, gains, args.episodes, 0)
        ok, sc = qualifies(m, train_paper), score(m, train_paper)
        print(row(f"x({a:g}, {b:g})", m)[:-1] + f"| {sc:.3f}{'' if ok else ' (out)'} |",
              flush=True)
        if ok and sc < best_score:
            best, best_score = (a, b), sc
    if best is None:
        print("no candidate qualifies")
        return
    print(f"\nbest on training seeds: x{best}, score {best_score:.3f}")
    tuned = replace(base, tracking_k_fp_scale=best[0], tracking_k_fd_scale=best[1])
    print(f"held-out seeds {HELD_OUT_SEED}..{HELD_OUT_SEED + args.held_out - 1}:")
    print("| gains | " + " | ".join(args.scenarios) + " |")
    print(row("paper", scenario_metrics(envs, paper, args.held_out, HELD_OUT_SEED)))
    print(row(f"tuned x{best}", scenario_metrics(envs, tuned, args.held_out, HELD_OUT_SEED)))


if __name__ == "__main__":
    main()
