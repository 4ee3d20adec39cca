"""Sweeps of residual training over seeds and scenarios on Ray Tune (``pip install -e '.[scale]'``).

``run_sweep(SweepSettings(...))`` runs one ``baselines.training.train`` per (scenario, seed) as
a Tune function trainable, each with ``cpus_per_trial`` CPUs, on a local Ray started here
(``address`` None) or on a running cluster (``"auto"``, ``"HOST:PORT"`` or
``"ray://HOST:PORT"``): the same call on a laptop and on a cluster. Each trial reports every
periodic evaluation of ``train`` to Tune (``steps``, force RMSE, path RMSE, completion, return)
as it happens, then scores the ``best/`` and the final model on held-out seeds
(``heldout_seed``..., disjoint from training and periodic-evaluation seeds, as
``benchmarks/bench_residual.py`` does) and reports them with its whole evaluation log, so the
report is built from what Tune returns (no file of a remote node is read).

``out_dir`` gets:

- ``sweep.json``: the settings, per trial the held-out scores of ``best/`` and of the final
  model, its evaluation log and wall time; per scenario the mean and std over seeds and the
  base controller(s) alone on the same held-out seeds;
- ``sweep.md``: the same as tables (one row per trial, then mean ± std and the baselines);
- ``learning_curve.png``: periodic-evaluation force RMSE and return against env steps, mean
  ± std over seeds per scenario, with the base controllers' levels;
- ``trials/<scenario>_seed<S>/``: each trial's training run (``train``'s files: model,
  ``best/``, logs); on a multi-node cluster ``out_dir`` must be a path every node can write
  (a shared file system), else these stay on the node that trained them;
- ``ray/``: Tune's own experiment folder (``storage_path``).

Ray is imported inside the functions: importing this module needs no Ray; a missing Ray is
``ScaleExtraMissingError`` before anything runs.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from baselines.files import claim_output_dir, write_json, write_text, write_with
from baselines.ray_cluster import check_address, check_ray, connect_ray
from baselines.residual import ResidualSettings
from baselines.training import EVAL_METRICS, TrainingSettings
from planners.parts import DEFAULT_PART

HELDOUT_SEED = 2_000_000
"""First held-out seed of the final scores (``bench_residual``'s): disjoint from the training
envs' seeds (seed + i) and the periodic evaluations' (``TrainingSettings.eval_seed``)."""
SCORED = (*EVAL_METRICS, "return_mean")
SWEEP_FILES = ("sweep.json", "sweep.md", "learning_curve.png", "trials", "ray")
"""What ``run_sweep`` writes into its output folder."""


@dataclass(frozen=True)
class SweepSettings:
    """A sweep: ``training`` (its seed and scenario replaced per trial) for every
    (scenario, seed), each trial with ``cpus_per_trial`` CPUs."""

    training: TrainingSettings = field(default_factory=TrainingSettings)
    residual: ResidualSettings = field(default_factory=ResidualSettings)
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    scenarios: tuple[str, ...] = ("randomized",)
    out_dir: str | Path = "sweep"
    address: str | None = None  # None: a local Ray started (and stopped) here
    cpus_per_trial: float = 1.0
    heldout_episodes: int = 10
    heldout_seed: int = HELDOUT_SEED
    overwrite: bool = False
    verbose: int = 1  # Tune's console output: 0 silent, 1 status, 2 trial results
    # more baselines beside the agents, by scenario then name, scored on the same held-out
    # seeds (``load_baselines``: e.g. bench_residual's calibrated and tuned references)
    extra_baselines: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ValueError("seeds: give at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must differ, got {list(self.seeds)}")
        if not self.scenarios or len(set(self.scenarios)) != len(self.scenarios):
            raise ValueError(f"scenarios: give one or more distinct names, got "
                             f"{list(self.scenarios)}")
        for scenario in self.scenarios:  # raises with the valid names
            replace(self.training, scenario=scenario)
        if not self.cpus_per_trial > 0:
            raise ValueError(f"cpus_per_trial must be > 0, got {self.cpus_per_trial}")
        if self.heldout_episodes < 1:
            raise ValueError(f"heldout_episodes must be >= 1, got {self.heldout_episodes}")
        check_address(self.address)


def load_baselines(path: str | Path, scenarios: tuple[str, ...], heldout_seed: int,
                   heldout_episodes: int) -> dict[str, dict[str, dict[str, float]]]:
    """Baselines from a ``benchmarks/bench_residual.py`` ``report.json`` (its ``scenario``,
    ``eval_seeds`` and ``baselines``: name -> {"scores": metrics}) to show beside the agents:
    ``{scenario: {name: metrics}}``. ``ValueError`` naming the mismatch unless its scenario is
    one of ``scenarios`` and its held-out seeds are the sweep's (other seeds: not comparable)."""
    p = Path(path)
    try:
        raw = json.loads(p.read_text())
        scenario, seeds = raw["scenario"], [int(v) for v in raw["eval_seeds"]]
        found = {str(name): {k: float(v) for k, v in entry["scores"].items()
                             if isinstance(v, (int, float))}
                 for name, entry in raw["baselines"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"--baselines {p}: not a bench_residual report.json (scenario, "
                         f"eval_seeds, baselines.NAME.scores): {type(exc).__name__}: {exc}"
                         ) from exc
    if scenario not in scenarios:
        raise ValueError(f"--baselines {p} is on scenario {scenario!r}, not one of the sweep's "
                         f"{list(scenarios)}")
    wanted = [heldout_seed, heldout_seed + heldout_episodes - 1]
    if seeds != wanted:
        raise ValueError(f"--baselines {p} was scored on seeds {seeds[0]}-{seeds[1]}, the sweep "
                         f"on {wanted[0]}-{wanted[1]}: give --heldout-seed {seeds[0]} "
                         f"--heldout-episodes {seeds[1] - seeds[0] + 1} to compare")
    missing = [n for n, m in found.items() if not set(SCORED) <= set(m)]
    if missing:
        raise ValueError(f"--baselines {p}: {missing} lack some of {list(SCORED)}")
    return {scenario: found}


def trial_name(scenario: str, seed: int) -> str:
    return f"{scenario}_seed{seed}"


def prepare_sweep_dir(out_dir: str | Path, overwrite: bool = False) -> Path:
    """The output folder (absolute: trials run elsewhere), made if needed; one that holds a
    sweep (any of ``SWEEP_FILES``) is refused unless ``overwrite``, which removes it first."""
    return claim_output_dir(Path(out_dir).resolve(), SWEEP_FILES, "a sweep", overwrite)


def heldout_scores(agent_dir: Path, scenario: str, episodes: int, seed: int) -> dict[str, float]:
    """A saved agent's metrics (``evaluate_with_return``) on ``episodes`` held-out seeds."""
    from baselines.agent_files import load_residual_policy
    from baselines.training import evaluate_with_return

    env, policy = load_residual_policy(agent_dir, scenario)
    try:
        return evaluate_with_return(env, policy, episodes, seed)
    finally:
        env.close()


def base_scores(settings: SweepSettings, scenario: str) -> dict[str, dict[str, float]]:
    """The base controller (and the reference, if the base is another) alone on the held-out
    seeds of ``scenario``: the baselines beside the agents."""
    from baselines.residual import make_base_policy
    from baselines.training import evaluate_with_return
    from surface_finish_env.scenarios import make_scenario_env

    env = make_scenario_env(scenario, **settings.training.env_options)
    names = dict.fromkeys([settings.residual.base, "reference"])
    return {name: evaluate_with_return(env, make_base_policy(env, name),
                                       settings.heldout_episodes, settings.heldout_seed)
            for name in names}


def sweep_trial(config: dict[str, Any], settings: SweepSettings) -> None:
    """The Tune function trainable: one ``train`` run, each periodic evaluation reported to
    Tune, then the held-out scores of ``best/`` and the final model in a last report."""
    from unittest import mock

    from ray import tune

    import baselines.training as training

    seed, scenario = int(config["seed"]), str(config["scenario"])
    run_dir = Path(settings.out_dir) / "trials" / trial_name(scenario, seed)
    train_settings = replace(settings.training, seed=seed, scenario=scenario,
                             progress_bar=False)

    class ReportingLog(training._EvalLog):
        """``train``'s evaluation log, each row also reported to Tune as it is written."""

        def append(self, row: dict[str, float]) -> None:
            super().append(row)
            tune.report({**{k: float(v) for k, v in row.items()}, "final": 0})

    t0 = time.perf_counter()
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    with mock.patch.object(training, "_EvalLog", ReportingLog):
        result = training.train(train_settings, settings.residual, run_dir, overwrite=True)
    scores = {"final": heldout_scores(run_dir, scenario, settings.heldout_episodes,
                                      settings.heldout_seed)}
    best = run_dir / "best"
    scores["best"] = (heldout_scores(best, scenario, settings.heldout_episodes,
                                     settings.heldout_seed) if best.is_dir() else None)
    last = result.evaluations[-1]
    tune.report({
        **{k: float(v) for k, v in last.items()}, "final": 1,
        **{f"heldout_{which}_{k}": (float("nan") if s is None else float(s[k]))
           for which, s in scores.items() for k in SCORED},
        "trial_wall_time_s": time.perf_counter() - t0,
        "learn_wall_time_s": result.wall_time_s, "timesteps": result.timesteps,
        "run_dir": str(run_dir),
        "eval_log_json": json.dumps(list(result.evaluations)),
        "eval_base_json": json.dumps(result.base_metrics),
        "heldout_json": json.dumps(scores),
    })


def run_sweep(settings: SweepSettings) -> dict[str, Any]:
    """Run the sweep (module docstring); returns what ``sweep.json`` holds."""
    check_ray()
    check_address(settings.address)
    out = prepare_sweep_dir(settings.out_dir, settings.overwrite)
    settings = replace(settings, out_dir=out)
    import ray
    from ray import tune

    connect_ray(settings.address)
    t0 = time.perf_counter()
    try:
        trainable = tune.with_resources(tune.with_parameters(sweep_trial, settings=settings),
                                        {"cpu": settings.cpus_per_trial})
        tuner = tune.Tuner(
            trainable,
            param_space={"seed": tune.grid_search(list(settings.seeds)),
                         "scenario": tune.grid_search(list(settings.scenarios))},
            tune_config=tune.TuneConfig(
                trial_name_creator=lambda t: trial_name(t.config["scenario"], t.config["seed"]),
                trial_dirname_creator=lambda t: trial_name(t.config["scenario"],
                                                           t.config["seed"])),
            run_config=tune.RunConfig(name="sweep", storage_path=str(out / "ray"),
                                      verbose=settings.verbose),
        )
        grid = tuner.fit()
        cluster = {"address": settings.address or "local",
                   "cpus": ray.cluster_resources().get("CPU")}
    finally:
        ray.shutdown()
    wall = time.perf_counter() - t0
    trials = [_trial_record(result) for result in grid]
    trials.sort(key=lambda t: (t["scenario"], t["seed"]))
    report = build_report(settings, trials, wall, cluster)
    write_reports(report, out)
    return report


def _trial_record(result: Any) -> dict[str, Any]:
    config = result.config
    record: dict[str, Any] = {"scenario": config["scenario"], "seed": int(config["seed"]),
                              "error": None if result.error is None else _last_line(result.error)}
    metrics = result.metrics or {}
    if result.error is None and metrics.get("final") == 1:
        record.update(
            scores=json.loads(metrics["heldout_json"]),
            evaluations=json.loads(metrics["eval_log_json"]),
            eval_base=json.loads(metrics["eval_base_json"]),
            trial_wall_time_s=metrics["trial_wall_time_s"],
            learn_wall_time_s=metrics["learn_wall_time_s"],
            timesteps=int(metrics["timesteps"]), run_dir=metrics["run_dir"],
            reports=int(metrics.get("training_iteration", 0)))
    elif record["error"] is None:
        record["error"] = "the trial ended without its final report"
    return record


def _last_line(error: BaseException) -> str:
    """A trial's error as its last line (Ray's message carries the remote traceback)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[-1] if lines else type(error).__name__


def _mean_std(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(a)), "std": float(np.std(a)), "n": int(a.size)}


def build_report(settings: SweepSettings, trials: list[dict[str, Any]], wall_time_s: float,
                 cluster: dict[str, Any]) -> dict[str, Any]:
    """``sweep.json``'s content: the trials, and per scenario the mean and std over seeds of
    the held-out scores (``best/`` and final) beside the base controllers alone."""
    scenarios = {}
    for scenario in settings.scenarios:
        done = [t for t in trials if t["scenario"] == scenario and t["error"] is None]
        aggregate = {}
        for which in ("best", "final"):
            scored = [t["scores"][which] for t in done if t["scores"][which] is not None]
            aggregate[which] = ({k: _mean_std([s[k] for s in scored]) for k in SCORED}
                                if scored else None)
        baselines = base_scores(settings, scenario)
        for name, metrics in settings.extra_baselines.get(scenario, {}).items():
            baselines.setdefault(name, metrics)  # ours, computed here, win on a name clash
        scenarios[scenario] = {"agents": aggregate, "baselines": baselines,
                               "trials_done": len(done)}
    return {
        "training": {**asdict(settings.training), "net_arch": list(settings.training.net_arch)},
        "residual": asdict(settings.residual), "seeds": list(settings.seeds),
        "scenarios": list(settings.scenarios), "cpus_per_trial": settings.cpus_per_trial,
        "heldout_episodes": settings.heldout_episodes,
        "heldout_seeds": [settings.heldout_seed,
                          settings.heldout_seed + settings.heldout_episodes - 1],
        "cluster": cluster, "sweep_wall_time_s": wall_time_s,
        "aggregate": scenarios, "trials": trials,
    }


def markdown_tables(report: dict[str, Any]) -> str:
    """``sweep.md``: per scenario, one row per trial, the mean ± std over seeds, the
    baselines alone, all on the held-out seeds."""
    seeds = report["heldout_seeds"]
    part = report["training"].get("workpiece") or DEFAULT_PART
    lines = [f"# Sweep: {report['training']['algo'].upper()} residual on "
             f"{report['residual']['base']}, {report['training']['timesteps']} steps per trial, "
             f"{report['training']['robot']} on {part}",
             "", f"Held-out seeds {seeds[0]}-{seeds[1]} ({report['heldout_episodes']} episodes); "
             f"sweep wall time {report['sweep_wall_time_s']:.0f} s on "
             f"{report['cluster']['address']} Ray ({report['cluster']['cpus']} CPUs, "
             f"{report['cpus_per_trial']} per trial).", ""]
    head = ("| policy | seed | force RMSE [N] | force mean [N] | path RMSE [mm] | completion | "
            "return | vs reference | train wall [s] |")
    rule = "|---|---|---|---|---|---|---|---|---|"

    def row(name, seed, m, ref, wall=""):
        if m is None:
            return f"| {name} | {seed} | - | - | - | - | - | - | {wall} |"
        rel = 100.0 * (m["force_rmse_N"] / ref - 1.0)
        return (f"| {name} | {seed} | {m['force_rmse_N']:.3f} | {m['force_mean_N']:.3f} | "
                f"{1e3 * m['path_rmse_m']:.3f} | {m['completion_rate']:.2f} | "
                f"{m['return_mean']:.1f} | {rel:+.1f} % | {wall} |")

    for scenario, agg in report["aggregate"].items():
        ref = agg["baselines"]["reference"]["force_rmse_N"]
        lines += [f"## {scenario}", "", head, rule]
        for t in report["trials"]:
            if t["scenario"] != scenario:
                continue
            if t["error"] is not None:
                lines.append(f"| agent | {t['seed']} | failed: {t['error'][:60]} | | | | | | |")
                continue
            for which in ("best", "final"):
                lines.append(row(f"agent {which}", t["seed"], t["scores"][which], ref,
                                 f"{t['trial_wall_time_s']:.0f}"))
        for which in ("best", "final"):
            a = agg["agents"][which]
            if a is None:
                continue
            ms = {k: a[k]["mean"] for k in SCORED}
            sd = {k: a[k]["std"] for k in SCORED}
            rel = 100.0 * (ms["force_rmse_N"] / ref - 1.0)
            lines.append(f"| **agent {which}, mean ± std** | {a['force_rmse_N']['n']} seeds | "
                         f"{ms['force_rmse_N']:.3f} ± {sd['force_rmse_N']:.3f} | "
                         f"{ms['force_mean_N']:.3f} ± {sd['force_mean_N']:.3f} | "
                         f"{1e3 * ms['path_rmse_m']:.3f} ± {1e3 * sd['path_rmse_m']:.3f} | "
                         f"{ms['completion_rate']:.2f} | {ms['return_mean']:.1f} ± "
                         f"{sd['return_mean']:.1f} | {rel:+.1f} % | |")
        for name, m in agg["baselines"].items():
            lines.append(row(f"{name} alone", "-", m, ref))
        lines.append("")
    return "\n".join(lines)


def learning_curves(report: dict[str, Any]) -> dict[str, dict[str, list[float]]]:
    """Per scenario: the periodic-evaluation steps and the mean and std over seeds of the
    force RMSE and the return at each (over the trials that reached that step)."""
    curves = {}
    for scenario in report["scenarios"]:
        done = [t for t in report["trials"] if t["scenario"] == scenario and t["error"] is None]
        steps = sorted({r["steps"] for t in done for r in t["evaluations"]})
        curve: dict[str, list[float]] = {"steps": [float(s) for s in steps], "n": []}
        for key in ("force_rmse_N", "return_mean"):
            curve[f"{key}_mean"], curve[f"{key}_std"] = [], []
        for step in steps:
            rows = [r for t in done for r in t["evaluations"] if r["steps"] == step]
            curve["n"].append(float(len(rows)))
            for key in ("force_rmse_N", "return_mean"):
                values = [r[key] for r in rows]
                curve[f"{key}_mean"].append(float(np.mean(values)))
                curve[f"{key}_std"].append(float(np.std(values)))
        curve["base"] = done[0]["eval_base"] if done else {}
        curves[scenario] = curve
    return curves


def plot_sweep_curves(curves: dict[str, dict[str, Any]], path: Path, title: str = "") -> Path:
    """Mean ± std over seeds of the periodic-evaluation force RMSE and return, per scenario,
    with the base controllers alone (on the same periodic-evaluation seeds) as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in ((axes[0], "force_rmse_N", "eval force RMSE [N]"),
                           (axes[1], "return_mean", "eval return (env reward, unshaped)")):
        for scenario, c in curves.items():
            steps = np.asarray(c["steps"])
            mean, std = np.asarray(c[f"{key}_mean"]), np.asarray(c[f"{key}_std"])
            n = int(max(c["n"], default=0))
            (line,) = ax.plot(steps, mean, "o-", label=f"agent, {scenario} (mean ± std, {n} "
                                                         "seeds)")
            ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.25)
            for (name, m), style in zip(c["base"].items(), ("--", ":"), strict=False):
                ax.axhline(m[key], color=line.get_color(), linestyle=style,
                           label=f"{name} alone, {scenario}")
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    write_with(path, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return path


def write_reports(report: dict[str, Any], out: Path) -> list[Path]:
    """``sweep.json``, ``sweep.md`` and ``learning_curve.png`` into ``out``, atomically."""
    curves = learning_curves(report)
    report["learning_curves"] = curves
    files = [write_json(out / "sweep.json", report),
             write_text(out / "sweep.md", markdown_tables(report) + "\n")]
    if any(c["steps"] for c in curves.values()):
        files.append(plot_sweep_curves(
            curves, out / "learning_curve.png",
            title=f"{report['training']['algo'].upper()} residual on "
                  f"{report['residual']['base']}: periodic evaluations over seeds"))
    return files
