"""The command line: bad input is one named line on stderr and exit status 2, before any
expensive work; outputs land where asked."""

import json
import time

import numpy as np
import pytest

from baselines.cli import build_parser, main


@pytest.mark.parametrize("argv, message", [
    (["evaluate", "--episodes", "0"], "--episodes must be >= 1"),
    (["evaluate", "--json", "no/such/folder/m.json"], "folder no/such/folder does not exist"),
    (["evaluate", "--video", "run.avi"], "video run.avi must end in .mp4 or .gif"),
    (["evaluate", "--plots", "no/such/folder/figs"], "folder no/such/folder does not exist"),
    (["evaluate", "--policy", "pid"], "unknown policy 'pid'; valid policies"),
    (["evaluate", "--policy", "residual:no_such_agent"], "no such folder"),
    (["waypoints", "--out", "wp.txt"], "--out wp.txt must end in .npy"),
    (["waypoints", "--out", "wp.npy", "--count", "1"], "count must be >= 2"),
    (["waypoints", "--out", "wp.npy", "--placement", "1", "2"], "placement must be 3"),
    (["bench", "--json", "no/such/folder/b.json"], "folder no/such/folder does not exist"),
])
def test_bad_input_is_one_line_and_exit_2_at_once(argv, message, capsys, tmp_path,
                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    start = time.perf_counter()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("surface-finish ")
    assert time.perf_counter() - start < 15.0  # named before any episode or solve
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("argv", [["bench", "--steps", "0"], ["bench", "--repeats", "0"],
                                  ["bench", "--action", "0", "0", "nan", "0", "0", "0"]])
def test_bench_rejects_degenerate_runs(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert "must be" in capsys.readouterr().err


def test_evaluate_help_says_which_seeds_run():
    text = build_parser()._subparsers._group_actions[0].choices["evaluate"].format_help()
    assert "seeds SEED ... SEED+N-1" in text


def test_evaluate_writes_strict_json_without_null_reasons_when_all_are_defined(tmp_path):
    out = tmp_path / "m.json"
    assert main(["evaluate", "--policy", "naive", "--episodes", "1", "--no-progress",
                 "--json", str(out)]) == 0
    metrics = json.loads(out.read_text())
    assert metrics["completion_rate"] == 1.0 and np.isfinite(metrics["force_rmse_N"])
    assert "null_reasons" not in metrics


def test_evaluate_writes_null_with_its_reason_end_to_end(tmp_path, monkeypatch):
    """A policy that never moves the tool never reaches the middle of the path, so the
    tracking figures (over its middle 90 %) have no value: the command's JSON holds ``null``
    for each, strict JSON (no NaN), and ``null_reasons`` says why for each null key."""
    import baselines.policy_loading as loading

    real = loading.load_policy

    class Still:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(6), state

    def still_policy(spec, scenario, robot=None, **kwargs):
        env, _ = real("naive", scenario, robot=robot, **kwargs)
        env.unwrapped.time_limit_s = 0.5  # not the whole time limit of a still tool
        return env, Still()

    monkeypatch.setattr(loading, "load_policy", still_policy)
    out = tmp_path / "m.json"
    assert main(["evaluate", "--policy", "naive", "--episodes", "1", "--no-progress",
                 "--json", str(out)]) == 0
    text = out.read_text()
    assert "NaN" not in text and "Infinity" not in text
    metrics = json.loads(text)
    assert metrics["completion_rate"] == 0.0
    nulls = {k for k, v in metrics.items() if v is None}
    assert "force_rmse_N" in nulls and "path_rmse_m" in nulls
    assert set(metrics["null_reasons"]) == nulls
    assert all(isinstance(why, str) and why for why in metrics["null_reasons"].values())


def test_waypoints_writes_exactly_the_named_file(tmp_path):
    out = tmp_path / "wp.npy"
    assert main(["waypoints", "--robot", "ur5", "--count", "5", "--out", str(out)]) == 0
    q = np.load(out)
    assert q.shape == (5, 6) and list(tmp_path.iterdir()) == [out]


def test_demo_help_shows_its_defaults():
    text = build_parser()._subparsers._group_actions[0].choices["demo"].format_help()
    for default in ("(default: ur10)", "(default: 44)", "(default: nominal)",
                    "(default: demo_output)"):
        assert default in " ".join(text.split()), default
