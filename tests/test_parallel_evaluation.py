"""``evaluate --workers K``: episodes over local processes give the serial run's metrics."""

from __future__ import annotations

import functools
import importlib.util
import json
import math

import numpy as np
import pytest

from baselines.cli import main
from baselines.evaluation import evaluate_episodes, evaluate_episodes_parallel
from baselines.policy_loading import load_policy

# randomized: each seed draws another registration error, stiffness and sensor bias, so the
# episodes differ and a result merged out of seed order shows.
SCENARIO, EPISODES, SEED = "randomized", 4, 3


def _close(a: float, b: float, tol: float = 1e-9) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol


@pytest.mark.slow
def test_workers_give_the_serial_metrics_episode_by_episode():
    env, policy = load_policy("reference", SCENARIO)
    serial = evaluate_episodes(env, policy, EPISODES, SEED)
    factory = functools.partial(load_policy, "reference", SCENARIO)
    parallel = evaluate_episodes_parallel(factory, EPISODES, SEED, workers=2)

    rmse = [m["force_rmse_N"] for m in serial.per_episode]
    assert len(set(rmse)) == EPISODES, "episodes must differ for the order to be tested"
    assert len(parallel.per_episode) == EPISODES
    for s, p in zip(serial.per_episode, parallel.per_episode, strict=True):
        assert s["termination_reason"] == p["termination_reason"]
        for key, value in s.items():
            if key != "termination_reason":
                assert _close(value, p[key]), (key, value, p[key])
    for key, value in serial.metrics.items():
        if key != "steps_per_s":  # a timing
            assert _close(value, parallel.metrics[key]), (key, value, parallel.metrics[key])
    for s, p in zip(serial.logs, parallel.logs, strict=True):
        np.testing.assert_allclose(p.filtered_normal_force_N, s.filtered_normal_force_N,
                                   rtol=0, atol=1e-9)
    for s, p in zip(serial.tip_paths_world, parallel.tip_paths_world, strict=True):
        np.testing.assert_allclose(p, s, rtol=0, atol=1e-9)
    assert parallel.metrics["steps_per_s"] > 0


@pytest.mark.slow
def test_cli_workers_writes_the_serial_json(tmp_path):
    """The CLI path: episode 0 in this process, the others in two workers."""
    out = {}
    for workers in (1, 2):
        path = tmp_path / f"w{workers}.json"
        assert main(["evaluate", "--scenario", SCENARIO, "--episodes", "3", "--seed", str(SEED),
                     "--workers", str(workers), "--no-progress", "--json", str(path)]) == 0
        out[workers] = json.loads(path.read_text())
    serial, parallel = out[1], out[2]
    assert serial.keys() == parallel.keys()
    for key, value in serial.items():
        if key != "steps_per_s":
            assert _close(value, parallel[key]), (key, value, parallel[key])


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_bad_workers_is_refused_by_the_parser(value, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--workers", value, "--episodes", "2"])
    assert exit_info.value.code == 2
    assert "--workers" in capsys.readouterr().err


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"workers": 0}, "workers must be >= 1"),
    ({"episodes": 0}, "episodes must be >= 1"),
    ({"start_method": "fork"}, "MuJoCo/EGL state"),
])
def test_bad_parallel_arguments_are_named_before_any_worker_starts(kwargs, message):
    def never_called():  # not picklable either: an error only if a worker were started
        raise AssertionError("no worker may start")

    args = {"episodes": 2, "seed": 0, "workers": 2, **kwargs}
    with pytest.raises(ValueError, match=message):
        evaluate_episodes_parallel(never_called, **args)


HAVE_RAY = importlib.util.find_spec("ray") is not None


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed (the scale extra: "
                    "pip install -e '.[scale]')")
def test_workers_as_ray_actors_give_the_serial_metrics():
    from baselines.evaluation import evaluate_episodes_ray

    env, policy = load_policy("reference", SCENARIO)
    serial = evaluate_episodes(env, policy, 3, SEED)
    factory = functools.partial(load_policy, "reference", SCENARIO)
    on_ray = evaluate_episodes_ray(factory, 3, SEED, workers=2,
                                   first_episode=load_policy("reference", SCENARIO))
    for s, p in zip(serial.per_episode, on_ray.per_episode, strict=True):
        for key, value in s.items():
            assert value == p[key] if key == "termination_reason" else _close(value, p[key])


@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed")
def test_a_bad_ray_address_is_named_before_any_episode(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["evaluate", "--workers", "2", "--address", "http://x", "--json", str(out),
                 "--no-progress"]) == 2
    assert "is not a Ray address" in capsys.readouterr().err
    assert not out.exists()
