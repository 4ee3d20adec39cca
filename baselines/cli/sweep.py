"""``surface-finish sweep``: residual trainings over seeds (and scenarios) on Ray Tune.

One ``surface-finish train`` run per (scenario, seed) as a Tune trial, on a local Ray (no
--address) or a running cluster (--address auto | HOST:PORT | ray://HOST:PORT); the report
(sweep.md, sweep.json, learning_curve.png in --out) aggregates over seeds beside the base
controllers alone on held-out seeds. Needs the scale extra: pip install -e '.[scale]'.
"""

from __future__ import annotations

import argparse

from baselines.cli.common import (
    add_field_argument,
    add_schedule_arguments,
    check_workpiece,
    choices_text,
    fail,
    positive_int,
)


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from baselines.algorithms import ALGORITHMS
    from baselines.residual import BASE_POLICIES, ResidualSettings
    from baselines.sweep import HELDOUT_SEED
    from baselines.training import TrainingSettings
    from planners.parts import BUILTIN_PARTS
    from planners.robot import ROBOT_URDFS
    from surface_finish_env.scenarios import SCENARIOS

    p = subparsers.add_parser("sweep", help="residual trainings over seeds on Ray Tune "
                                            "(pip install -e '.[scale]')", description=__doc__)
    t, r = TrainingSettings, ResidualSettings
    add_field_argument(p, "--algo", t, "algo", choices_text(ALGORITHMS), choices=ALGORITHMS)
    p.add_argument("--scenario", nargs="+", default=["randomized"], choices=sorted(SCENARIOS),
                   help="training scenario(s); several: a trial per scenario and seed "
                        "(default: randomized)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4],
                   help="training seeds, a trial each (default: 0 1 2 3 4)")
    add_field_argument(p, "--timesteps", t, "timesteps", "env steps per trial", type=int)
    add_field_argument(p, "--robot", t, "robot", "robot", choices=sorted(ROBOT_URDFS))
    add_field_argument(p, "--workpiece", t, "workpiece", "part: a built-in name ("
                       f"{', '.join(BUILTIN_PARTS)}) or a part file at the robot's default "
                       "placement", metavar="SOURCE")
    add_field_argument(p, "--base", r, "base", "base controller", choices=BASE_POLICIES)
    add_schedule_arguments(p, t, " (reported to Tune)")
    p.add_argument("--heldout-episodes", type=positive_int, default=10,
                   help="held-out episodes scoring best/ and the final model of each trial "
                        "(default: 10)")
    p.add_argument("--heldout-seed", type=int, default=HELDOUT_SEED,
                   help=f"first held-out seed (default: {HELDOUT_SEED}, bench_residual's)")
    p.add_argument("--baselines", default=None, metavar="REPORT.json",
                   help="more baselines beside the agents: a benchmarks/bench_residual.py "
                        "report.json on the same scenario and held-out seeds (its calibrated "
                        "and tuned references)")
    p.add_argument("--out", required=True, help="folder for the report and the trials' runs")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier sweep in --out (without it one is refused)")
    p.add_argument("--address", default=None,
                   help="Ray cluster: auto (started here with `ray start --head`), HOST:PORT "
                        "or ray://HOST:PORT (default: a local Ray started for this sweep)")
    p.add_argument("--cpus-per-trial", type=_positive_float, default=1.0,
                   help="CPUs Tune reserves per trial: trials run side by side while the "
                        "cluster has CPUs (default: 1)")
    p.add_argument("--quiet", action="store_true", help="no Tune status output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from baselines.cli.common import check_seed
    from baselines.files import OutputPathError
    from baselines.ray_cluster import RayAddressError, ScaleExtraMissingError, check_ray
    from baselines.residual import ResidualSettings
    from baselines.sweep import SweepSettings, prepare_sweep_dir, run_sweep
    from baselines.training import TrainingSettings

    try:
        for seed in args.seeds:
            check_seed(seed, "--seeds")
        check_seed(args.heldout_seed, "--heldout-seed")
        check_ray()
        extra = {}
        if args.baselines:
            from baselines.sweep import load_baselines

            extra = load_baselines(args.baselines, tuple(args.scenario), args.heldout_seed,
                                   args.heldout_episodes)
        settings = SweepSettings(
            training=TrainingSettings(
                algo=args.algo, scenario=args.scenario[0], timesteps=args.timesteps,
                robot=args.robot, workpiece=args.workpiece, learning_starts=args.learning_starts,
                eval_every_steps=args.eval_every_steps, eval_episodes=args.eval_episodes,
                checkpoint_every_steps=args.checkpoint_every_steps),
            residual=ResidualSettings(base=args.base), seeds=tuple(args.seeds),
            scenarios=tuple(args.scenario), out_dir=args.out, address=args.address,
            cpus_per_trial=args.cpus_per_trial, heldout_episodes=args.heldout_episodes,
            heldout_seed=args.heldout_seed, overwrite=args.overwrite,
            verbose=0 if args.quiet else 1, extra_baselines=extra)
        check_workpiece(args.robot, args.workpiece)
        prepare_sweep_dir(args.out, overwrite=args.overwrite)
        report = run_sweep(settings)
    except (ScaleExtraMissingError, RayAddressError, OutputPathError, ValueError) as exc:
        return fail("sweep", exc)
    failed = [t for t in report["trials"] if t["error"] is not None]
    print(f"sweep: {len(report['trials'])} trials in {report['sweep_wall_time_s']:.0f} s on "
          f"{report['cluster']['address']} Ray -> {args.out}")
    for scenario, agg in report["aggregate"].items():
        ref = agg["baselines"]["reference"]["force_rmse_N"]
        for which in ("best", "final"):
            a = agg["agents"][which]
            if a is not None:
                f = a["force_rmse_N"]
                print(f"  {scenario}: {which:5s} force RMSE {f['mean']:.3f} ± {f['std']:.3f} N "
                      f"over {f['n']} seeds (reference alone {ref:.3f} N)")
    for t in failed:
        print(f"  trial {t['scenario']} seed {t['seed']} failed: {t['error']}")
    return 1 if failed else 0
