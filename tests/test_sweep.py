"""``surface-finish sweep``: residual trainings over seeds on Ray Tune, local and on a cluster."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.cli import main

HAVE_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(not HAVE_RAY, reason="ray[tune] is not installed (the scale "
                               "extra: pip install -e '.[scale]')")

# 300 steps, an evaluation every 150: 3 periodic evaluations (150, 300, the end) per trial.
TINY = ["--timesteps", "300", "--learning-starts", "50", "--eval-every", "150",
        "--eval-episodes", "1", "--heldout-episodes", "1", "--checkpoint-every", "1000",
        "--quiet"]


def test_sweep_without_ray_names_the_extra(monkeypatch, tmp_path, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "ray" else real(name, *a))
    out = tmp_path / "sweep"
    assert main(["sweep", "--seeds", "0", "--out", str(out), *TINY]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[scale]'" in err and err.count("\n") == 1
    assert not out.exists()


@needs_ray
@pytest.mark.parametrize(("extra", "message"), [
    (["--address", "http://head"], "is not a Ray address"),
    (["--seeds", "1", "1"], "seeds must differ"),
    (["--timesteps", "0"], "timesteps must be >= 1"),
    (["--workpiece", "teapot"], "teapot: neither a built-in part"),
])
def test_bad_sweep_input_is_named_before_any_work(extra, message, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--out", str(out), *TINY, *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@needs_ray
def test_sweep_refuses_an_earlier_sweep(tmp_path, capsys):
    (tmp_path / "sweep.json").write_text("{}")
    assert main(["sweep", "--seeds", "0", "--out", str(tmp_path), *TINY]) == 2
    assert "already holds a sweep" in capsys.readouterr().err
    assert json.loads((tmp_path / "sweep.json").read_text()) == {}


def _check_report(out: Path, seeds: list[int]) -> dict:
    report = json.loads((out / "sweep.json").read_text())
    trials = report["trials"]
    assert [t["seed"] for t in trials] == seeds
    assert all(t["error"] is None for t in trials), [t["error"] for t in trials]
    for t in trials:
        # every periodic evaluation of train() reached Tune as it happened, then the final one
        assert t["reports"] == len(t["evaluations"]) + 1
        assert [r["steps"] for r in t["evaluations"]][:2] == [150, 300]
        run_dir = Path(t["run_dir"])
        written = json.loads((run_dir / "eval_log.json").read_text())["evaluations"]
        assert written == t["evaluations"]  # what Tune got is what train() wrote
        assert (run_dir / "model.zip").is_file()
        for which in ("best", "final"):
            assert np.isfinite(t["scores"][which]["force_rmse_N"])
    agents = report["aggregate"]["randomized"]["agents"]
    for which in ("best", "final"):
        values = [t["scores"][which]["force_rmse_N"] for t in trials]
        assert agents[which]["force_rmse_N"]["mean"] == pytest.approx(np.mean(values), abs=1e-12)
        assert agents[which]["force_rmse_N"]["std"] == pytest.approx(np.std(values), abs=1e-12)
        assert agents[which]["force_rmse_N"]["n"] == len(seeds)
    baselines = report["aggregate"]["randomized"]["baselines"]
    assert set(baselines) == {"reference"} and baselines["reference"]["completion_rate"] == 1.0
    curve = report["learning_curves"]["randomized"]
    first = [t["evaluations"][0]["force_rmse_N"] for t in trials]
    assert curve["force_rmse_N_mean"][0] == pytest.approx(np.mean(first), abs=1e-12)
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "sweep.md").read_text()
    assert "mean ± std" in table and "reference alone" in table
    return report


@needs_ray
@pytest.mark.slow
def test_tiny_sweep_on_a_local_ray(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--seeds", "0", "1", "--out", str(out), *TINY]) == 0
    report = _check_report(out, [0, 1])
    assert report["cluster"]["address"] == "local"
    assert "force RMSE" in capsys.readouterr().out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@needs_ray
@pytest.mark.slow
def test_sweep_on_a_ray_head_started_with_ray_start(tmp_path):
    """The same command with --address, against `ray start --head` on this machine (its own
    port and temp dir; the head is stopped by its process group, no `ray stop`)."""
    ray_cli = Path(sys.executable).with_name("ray")
    if not ray_cli.exists():
        ray_cli = shutil.which("ray")
    port = _free_port()
    temp = Path("/tmp") / f"rayh{os.getpid()}"  # short: Ray's socket paths have a size limit
    head = subprocess.Popen(
        [str(ray_cli), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", f"--temp-dir={temp}", "--disable-usage-stats"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        address = f"127.0.0.1:{port}"
        deadline = time.monotonic() + 120
        while True:  # the GCS is up when its port answers
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert head.poll() is None, "ray start --head exited"
            assert time.monotonic() < deadline, "the Ray head did not come up in 120 s"
            time.sleep(1)
        out = tmp_path / "sweep"
        assert main(["sweep", "--seeds", "3", "--out", str(out), "--address", address,
                     *TINY]) == 0
        report = _check_report(out, [3])
        assert report["cluster"]["address"] == address
        assert report["cluster"]["cpus"] == 2.0
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)


def test_rllib_creator_builds_the_env_in_any_process_without_ray():
    """What RLlib's env runners call: the plain env or the residual env, from env_config."""
    from baselines.residual import ResidualEnv
    from baselines.rllib_env import make_env
    from surface_finish_env.env import SurfaceFinishEnv

    plain = make_env({"scenario": "randomized", "robot": "ur5"})
    assert isinstance(plain, SurfaceFinishEnv) and plain.robot.name == "ur5"
    assert plain.observation_space.shape == (28,) and plain.action_space.shape == (6,)
    residual = make_env({"scenario": "nominal", "residual": {"force_scale_N": 2.0}})
    assert isinstance(residual, ResidualEnv) and residual.settings.force_scale_N == 2.0
    obs, _ = residual.reset(seed=0)
    assert obs.shape == (45,) and residual.action_space.shape == (7,)
    with pytest.raises(ValueError):
        make_env({"no_such_option": 1})


@pytest.mark.slow
def test_one_ppo_iteration_on_rllib():
    """Runs where ray[rllib] is installed: it pins gymnasium 1.2.2, so it lives in an
    environment of its own (docs/scale_out.md); skipped in the main one."""
    ppo = pytest.importorskip("ray.rllib.algorithms.ppo", reason="ray[rllib] is not installed "
                              "(it pins gymnasium 1.2.2: an environment of its own, "
                              "docs/scale_out.md)")
    import ray

    PPOConfig = ppo.PPOConfig  # noqa: N806

    from baselines.rllib_env import ENV_NAME, register

    ray.init(address="local", num_cpus=2, include_dashboard=False)
    try:
        register()
        config = (PPOConfig()
                  .environment(ENV_NAME, env_config={"scenario": "nominal", "residual": True})
                  .env_runners(num_env_runners=1, rollout_fragment_length=200)
                  .training(train_batch_size_per_learner=400, minibatch_size=100,
                            num_epochs=1))
        assert config.enable_rl_module_and_learner  # the new API stack
        algo = config.build_algo()
        result = algo.train()
        algo.stop()
    finally:
        ray.shutdown()
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 400


def _bench_report(tmp_path, scenario="randomized", seeds=(2_000_000, 2_000_000)):
    metrics = {"force_rmse_N": 0.59, "force_mean_N": 9.9, "path_rmse_m": 0.0017,
               "completion_rate": 1.0, "return_mean": -420.0, "return_std": 1.0}
    path = tmp_path / "report.json"
    path.write_text(json.dumps({"scenario": scenario, "eval_seeds": list(seeds), "baselines": {
        "reference": {"scores": {**metrics, "force_rmse_N": 1.04}},
        "calibrated": {"offset_N": 1.0, "scores": metrics}}}))
    return path


def test_the_report_aggregates_over_seeds_beside_the_baselines(tmp_path):
    """No Ray needed: the table and curves from trial records as the trials report them."""
    from baselines.sweep import SweepSettings, build_report, load_baselines, write_reports
    from baselines.training import TrainingSettings

    extra = load_baselines(_bench_report(tmp_path), ("randomized",), 2_000_000, 1)
    settings = SweepSettings(training=TrainingSettings(timesteps=300), seeds=(0, 1, 2),
                             heldout_episodes=1, extra_baselines=extra)

    def trial(seed, best, final, curve):
        def scores(f):
            return {"force_rmse_N": f, "force_mean_N": 9.0, "path_rmse_m": 0.001,
                    "completion_rate": 1.0, "return_mean": -400.0 - f, "return_std": 0.0}
        return {"scenario": "randomized", "seed": seed, "error": None,
                "scores": {"best": scores(best), "final": scores(final)},
                "evaluations": [{"steps": 150 * (i + 1), "force_rmse_N": f, "return_mean": -f}
                                for i, f in enumerate(curve)],
                "eval_base": {"reference": {"force_rmse_N": 1.5, "return_mean": -1.5}},
                "trial_wall_time_s": 10.0, "reports": len(curve) + 1}

    trials = [trial(0, 1.0, 1.2, [1.6, 1.4]), trial(1, 1.2, 1.3, [1.5, 1.3]),
              trial(2, 0.8, 0.9, [1.4, 1.2]),
              {"scenario": "randomized", "seed": 3, "error": "RuntimeError: boom"}]
    report = build_report(settings, trials, 12.0, {"address": "local", "cpus": 2.0})
    agents = report["aggregate"]["randomized"]["agents"]
    assert agents["best"]["force_rmse_N"] == pytest.approx(
        {"mean": 1.0, "std": np.std([1.0, 1.2, 0.8]), "n": 3})
    assert agents["final"]["force_rmse_N"]["mean"] == pytest.approx(np.mean([1.2, 1.3, 0.9]))
    baselines = report["aggregate"]["randomized"]["baselines"]
    assert set(baselines) == {"reference", "calibrated"}
    assert baselines["reference"]["force_rmse_N"] != 1.04  # computed here, not the file's
    assert baselines["calibrated"]["force_rmse_N"] == 0.59
    write_reports(report, tmp_path)
    curve = json.loads((tmp_path / "sweep.json").read_text())["learning_curves"]["randomized"]
    assert curve["steps"] == [150.0, 300.0]
    assert curve["force_rmse_N_mean"] == pytest.approx([1.5, 1.3])
    assert curve["force_rmse_N_std"] == pytest.approx([np.std([1.6, 1.5, 1.4])] * 2)
    table = (tmp_path / "sweep.md").read_text()
    assert "| **agent best, mean ± std** | 3 seeds | 1.000 ± 0.163 |" in table
    assert "calibrated alone" in table and "failed: RuntimeError: boom" in table
    assert (tmp_path / "learning_curve.png").stat().st_size > 0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"scenario": "nominal"}, "not one of the sweep's"),
    ({"seeds": (1_000_000, 1_000_009)}, "give --heldout-seed 1000000 --heldout-episodes 10"),
])
def test_baselines_of_other_seeds_or_scenarios_are_refused(kwargs, message, tmp_path):
    from baselines.sweep import load_baselines

    with pytest.raises(ValueError, match=message):
        load_baselines(_bench_report(tmp_path, **kwargs), ("randomized",), 2_000_000, 1)
