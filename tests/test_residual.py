"""Residual RL: the wrapper's math, its spaces, saving/loading, the training loop and the CLI."""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from baselines.agent_files import CONFIG_FILE, PolicyLoadError, load_residual_policy
from baselines.policies import reference_policy
from baselines.policy_loading import load_policy
from baselines.residual import (
    AGENT_OBSERVATION_SIZE,
    AGENT_OBSERVATION_SLICES,
    RESIDUAL_REWARD_TERMS,
    ResidualEnv,
    ResidualPolicy,
    ResidualSettings,
    make_residual_env,
)
from planners.controller.tcp_state import tcp_state
from surface_finish_env.env import OBSERVATION_SIZE, OBSERVATION_SLICES
from surface_finish_env.scenarios import make_scenario_env

SCENARIO = "randomized"  # noise, lag, bias: every random draw must line up
_Q = OBSERVATION_SLICES["joint_position_rad"]
_FORCE = OBSERVATION_SLICES["normal_force_N"]
OFFSET = AGENT_OBSERVATION_SLICES["force_offset"].start
TINY = dict(timesteps=200, learning_starts=50, eval_every_steps=100, eval_episodes=1,
            batch_size=32, net_arch=(16, 16), checkpoint_every_steps=100)


def test_zero_residual_reproduces_the_reference_exactly():
    wrapped = make_residual_env(SCENARIO, ResidualSettings(force_reward_scale=1.0))
    env = make_scenario_env(SCENARIO)
    policy = reference_policy(env)
    obs_w, _ = wrapped.reset(seed=7)
    obs, _ = env.reset(seed=7)
    start, steps = True, 0
    while True:
        action, _ = policy.predict(obs, episode_start=np.array([start]))
        start = False
        np.testing.assert_array_equal(obs_w[:OBSERVATION_SIZE], obs)
        np.testing.assert_array_equal(obs_w[OBSERVATION_SIZE:OBSERVATION_SIZE + 6], action)
        obs_w, reward_w, term_w, trunc_w, info_w = wrapped.step(np.zeros(7))
        obs, reward, term, trunc, info = env.step(action)
        np.testing.assert_array_equal(info_w["env_action"], action)
        assert reward_w == reward and (term_w, trunc_w) == (term, trunc)
        steps += 1
        if term or trunc:
            break
    assert info["termination_reason"] == "path_completed" and steps > 100
    np.testing.assert_array_equal(obs_w[:OBSERVATION_SIZE], obs)


@pytest.mark.parametrize("component", range(6))
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_full_twist_residual_moves_the_tool_by_exactly_the_scale(component, sign):
    settings = ResidualSettings(linear_scale_mps=0.005, normal_scale_mps=0.01,
                                angular_scale_rad_s=0.05, twist_time_constant_s=0.0)
    env = make_residual_env(SCENARIO, settings)
    obs, _ = env.reset(seed=1)
    base = obs[OBSERVATION_SIZE:OBSERVATION_SIZE + 6].astype(float)
    residual = np.zeros(7)
    residual[1 + component] = sign
    action = env.composer.compose(residual).astype(float)
    assert np.all(np.abs(action) < 1.0)  # no clipping at this state
    robot = env.unwrapped.robot
    qd = (action - base) * robot.velocity_limits
    twist = tcp_state(robot, robot.new_data(), obs[_Q].astype(float)).jacobian_tool @ qd
    expected = np.zeros(6)
    expected[component] = sign * settings.twist_scale[component]
    # float32 actions: ~1e-8 rad/s of rounding, 5e-3 m/s and 5e-2 rad/s scales
    np.testing.assert_allclose(twist, expected, rtol=0, atol=2e-7)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_force_residual_shifts_the_setpoint_from_the_next_step(sign):
    env = make_residual_env(SCENARIO, ResidualSettings(force_offset_time_constant_s=0.0))
    plain = make_scenario_env(SCENARIO)
    policy = reference_policy(plain)
    obs_w, _ = env.reset(seed=2)
    obs, _ = plain.reset(seed=2)
    first, _ = policy.predict(obs, episode_start=np.array([True]))
    np.testing.assert_array_equal(obs_w[OBSERVATION_SIZE:OBSERVATION_SIZE + 6], first)
    residual = np.zeros(7)
    residual[0] = sign
    obs_w, _, _, _, info = env.step(residual)
    assert info["force_offset_N"] == sign * 2.0
    assert obs_w[OFFSET] == sign  # Δf / force_scale_N
    obs, *_ = plain.step(first)
    np.testing.assert_array_equal(obs_w[:OBSERVATION_SIZE], obs)
    # the controller regulates f - Δf (setpoint f_d + Δf); contact is still judged on f
    expected, _ = policy.predict(obs, episode_start=np.array([False]),
                                 force_offset_N=sign * 2.0)
    np.testing.assert_array_equal(obs_w[OBSERVATION_SIZE:OBSERVATION_SIZE + 6], expected)
    unshifted, _ = reference_policy(plain).predict(obs, episode_start=np.array([True]))
    assert not np.allclose(expected, unshifted, atol=1e-6)  # the shift changed the command


def test_force_offset_follows_the_residual_through_the_documented_low_pass():
    settings = ResidualSettings(force_offset_time_constant_s=0.05)
    env = make_residual_env(SCENARIO, settings)
    obs, _ = env.reset(seed=5)
    alpha = 1.0 - np.exp(-env.unwrapped.dt / 0.05)
    residual = np.array([0.75, 0, 0, 0, 0, 0, 0])
    for n in range(1, 21):
        obs, _, _, _, info = env.step(residual)
        expected = 0.75 * 2.0 * (1.0 - (1.0 - alpha) ** n)
        assert info["force_offset_N"] == pytest.approx(expected, rel=1e-12)
        assert obs[OFFSET] == pytest.approx(expected / 2.0, rel=1e-6)  # float32 observation
    assert info["force_offset_N"] > 0.95 * 1.5  # 20 steps = 3.2 time constants
    obs, _ = env.reset(seed=5)
    assert obs[OFFSET] == 0.0 and env.composer.force_offset_N == 0.0  # reset with the episode


def test_twist_follows_the_residual_through_the_documented_low_pass():
    settings = ResidualSettings(normal_scale_mps=0.01, twist_time_constant_s=0.02)
    env = make_residual_env(SCENARIO, settings)
    env.reset(seed=5)
    alpha = 1.0 - np.exp(-env.unwrapped.dt / 0.02)
    residual = np.array([0, 0, 0, -0.5, 0, 0, 0])
    for n in range(1, 11):
        obs, *_ = env.step(residual)
        expected = -0.5 * 0.01 * (1.0 - (1.0 - alpha) ** n)
        assert env.composer.twist_tool[2] == pytest.approx(expected, rel=1e-12)
        assert obs[AGENT_OBSERVATION_SLICES['normal_velocity_residual']][0] == pytest.approx(
            expected / 0.01, rel=1e-6)
    np.testing.assert_array_equal(env.composer.twist_tool[[0, 1, 3, 4, 5]], 0.0)


def test_the_residual_waits_for_the_base_tare():
    """On a task that starts off the part the base tares its sensor first (0.1 s holding
    still): the residual has no effect then, and the tared error enters the observation."""
    env = make_residual_env("variable", ResidualSettings(normal_scale_mps=0.01,
                                                         twist_time_constant_s=0.0))
    env.reset(seed=0)
    steps = env.composer.base.tare_steps
    assert steps == round(0.1 / env.unwrapped.dt)
    for _ in range(steps):  # the readings at reset and after each step held still
        obs, _, _, _, info = env.step(np.ones(7))
        np.testing.assert_array_equal(info["env_action"], 0.0)
    zero = env.composer.base.sensor_zero_N(0)
    assert zero == pytest.approx(env.unwrapped._force_bias, abs=0.1)  # bias in free air
    obs, _, _, _, info = env.step(np.ones(7))
    assert np.any(info["env_action"] != 0.0)  # the tare is over
    history = obs[AGENT_OBSERVATION_SLICES['force_error_history']]
    reading = obs[OBSERVATION_SLICES["normal_force_N"]][0]
    assert history[0] == pytest.approx(reading - zero - 10.0, abs=1e-4)


def test_residual_and_env_actions_are_clipped():
    env = make_residual_env(SCENARIO, ResidualSettings(linear_scale_mps=50.0,
                                                       force_offset_time_constant_s=0.0))
    env.reset(seed=0)
    big = env.composer.compose(np.array([5.0, 0, 40.0, 0, 0, 0, 0]))
    env.reset(seed=0)
    unit = env.composer.compose(np.array([1.0, 0, 1.0, 0, 0, 0, 0]))
    np.testing.assert_array_equal(big, unit)  # residual clipped to [-1, 1]
    assert env.composer.force_offset_N == 2.0
    assert np.all(np.abs(unit) <= 1.0) and np.isclose(np.abs(unit).max(), 1.0)  # env clip
    with pytest.raises(ValueError, match="finite"):
        env.composer.compose(np.full(7, np.nan))


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
@pytest.mark.filterwarnings("ignore:.*observation space m.* value is")
def test_agent_observation_space_holds_the_base_command():
    env = make_residual_env(SCENARIO)
    assert env.observation_space.shape == (AGENT_OBSERVATION_SIZE,) == (45,)
    assert env.action_space.shape == (7,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, _ = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs in env.observation_space
    np.testing.assert_array_equal(obs[OBSERVATION_SIZE:OBSERVATION_SIZE + 6],
                                  env.composer.base_action)
    assert np.any(obs[OBSERVATION_SIZE:OBSERVATION_SIZE + 6] != 0.0) and obs[OFFSET] == 0.0
    check_env(env, skip_render_check=True)


def test_reward_is_the_env_reward_plus_the_documented_penalty():
    env = make_residual_env(SCENARIO, ResidualSettings(residual_penalty=0.5,
                                                       force_reward_scale=3.0))
    env.reset(seed=4)
    residual = np.array([0.5, 0.2, 0, 0, 0, 0, -0.4])
    total = dict.fromkeys(RESIDUAL_REWARD_TERMS, 0.0)
    for _ in range(5):
        _, reward, _, _, info = env.step(residual)
        assert info["reward_residual"] == pytest.approx(-0.5 * (0.25 + 0.04 + 0.16), rel=1e-12)
        assert info["reward_force_shaping"] == 2.0 * info["reward_force"] != 0.0
        assert reward == pytest.approx(sum(info[f"reward_{t}"] for t in RESIDUAL_REWARD_TERMS),
                                       rel=1e-12)
        for t in RESIDUAL_REWARD_TERMS:
            total[t] += info[f"reward_{t}"]
            assert info[f"return_{t}"] == pytest.approx(total[t], rel=1e-12)


def test_settings_reject_bad_options_with_the_valid_ones():
    from baselines.algorithms import algorithm_class
    from baselines.training import TrainingSettings, algorithm_kwargs

    with pytest.raises(ValueError, match=r"unknown base policy 'pid'; valid: \['reference'"):
        ResidualSettings(base="pid")
    with pytest.raises(ValueError, match="force_scale_N must be"):
        ResidualSettings(force_scale_N=-1.0)
    with pytest.raises(ValueError, match=r"unknown algo 'dqn'; valid algos: \['sac', 'td3'"):
        TrainingSettings(algo="dqn")
    with pytest.raises(ValueError, match="valid algos"):
        algorithm_class("a2c")
    with pytest.raises(ValueError, match="valid scenarios"):
        TrainingSettings(scenario="windy")
    with pytest.raises(ValueError, match="gamma"):
        TrainingSettings(gamma=1.5)
    ppo = algorithm_kwargs(TrainingSettings(algo="ppo", n_steps=64, batch_size=256))
    assert ppo["n_steps"] == 64 and ppo["batch_size"] == 64 and "buffer_size" not in ppo
    with pytest.raises(ValueError, match="ResidualEnv wraps a SurfaceFinishEnv"):
        import gymnasium

        ResidualEnv(gymnasium.make("Pendulum-v1"))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from baselines.training import TrainingSettings, train

    out = tmp_path_factory.mktemp("agent")
    return train(TrainingSettings(algo="sac", **TINY), ResidualSettings(), out)


def test_training_writes_everything_to_reload_and_inspect(trained):
    out = trained.out_dir
    for name in ("model.zip", "vecnormalize.pkl", CONFIG_FILE, "eval_log.csv",
                 "eval_log.json", "monitor.csv", "learning_curve.png"):
        assert (out / name).is_file(), name
    assert trained.timesteps >= 200
    assert [r["steps"] for r in trained.evaluations][:2] == [100, 200]
    log = json.loads((out / "eval_log.json").read_text())
    assert log["base"]["reference"]["completion_rate"] == 1.0
    assert 0.0 < log["base"]["reference"]["force_rmse_N"] < 5.0
    header = (out / "monitor.csv").read_text().splitlines()[1].split(",")
    assert {"r", "l", "return_force", "return_path", "is_success"} <= set(header)
    config = json.loads((out / CONFIG_FILE).read_text())
    assert config["algo"] == "sac" and config["settings"]["force_scale_N"] == 2.0
    assert any((out / "checkpoints").glob("model_*_steps.zip"))


def test_saved_agent_reloads_and_acts_exactly_like_the_trained_one(trained):
    env, loaded = load_residual_policy(trained.out_dir, SCENARIO)
    assert loaded.normalizer is not None
    twin = make_scenario_env(SCENARIO)
    live = ResidualPolicy(twin, trained.model, ResidualSettings(), trained.normalizer)
    wrapped = make_residual_env(SCENARIO)  # the training env, driven by the live model
    obs, _ = env.reset(seed=11)
    obs_w, _ = wrapped.reset(seed=11)
    start = np.array([True])
    for _ in range(30):
        action, _ = loaded.predict(obs, episode_start=start, deterministic=True)
        again, _ = live.predict(obs, episode_start=start, deterministic=True)
        np.testing.assert_array_equal(action, again)
        residual = live.agent_action(obs_w)
        np.testing.assert_array_equal(residual, loaded.last_residual)
        assert np.abs(residual).max() > 1e-3  # an untrained agent still acts: not vacuous
        obs_w, *_ = wrapped.step(residual)
        obs, *_ = env.step(action)
        np.testing.assert_array_equal(obs_w[:OBSERVATION_SIZE], obs)
        start = np.array([False])
    env2, policy2 = load_policy(f"residual:{trained.out_dir}", "nominal")
    assert env2.pad_stiffness_range_N_per_m is None  # the scenario asked for, not the trained
    assert isinstance(policy2, ResidualPolicy)


def test_loading_a_bad_directory_names_the_problem(tmp_path, trained):
    with pytest.raises(PolicyLoadError, match=f"missing {CONFIG_FILE}"):
        load_residual_policy(tmp_path, SCENARIO)
    (tmp_path / "model.zip").write_bytes((trained.out_dir / "model.zip").read_bytes())
    config = json.loads((trained.out_dir / CONFIG_FILE).read_text())
    (tmp_path / CONFIG_FILE).write_text(json.dumps({**config, "format_version": 99}))
    with pytest.raises(PolicyLoadError, match="format_version 99"):
        load_residual_policy(tmp_path, SCENARIO)
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    with pytest.raises(PolicyLoadError, match="missing vecnormalize.pkl"):
        load_residual_policy(tmp_path, SCENARIO)
    (tmp_path / "vecnormalize.pkl").write_text("not statistics\n")
    with pytest.raises(PolicyLoadError, match=r"vecnormalize.pkl is not saved VecNormalize "
                                              r"statistics \(a text file\)"):
        load_residual_policy(tmp_path, SCENARIO)


def test_a_saved_agent_refuses_another_robot_and_foreign_models(tmp_path, trained):
    """The agent's base controller and observations are its robot's: evaluating it on
    another robot is refused, not silently run on the saved one."""
    with pytest.raises(PolicyLoadError, match="was trained on ur10; it cannot drive ur5"):
        load_policy(f"residual:{trained.out_dir}", SCENARIO, robot="ur5")
    env, _ = load_policy(f"residual:{trained.out_dir}", SCENARIO, robot="ur10")
    assert env.robot.name == "ur10"
    import zipfile

    bad = tmp_path / "model.zip"
    with zipfile.ZipFile(trained.out_dir / "model.zip") as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():  # the model without the pickled data (its spaces)
            if item.filename != "data":
                dst.writestr(item, src.read(item.filename))
    from baselines.agent_files import load_model

    with pytest.raises(PolicyLoadError, match=r"model.zip is not a saved SAC model \(a zip"):
        load_model("sac", bad)
    (tmp_path / "text.zip").write_text("hello")
    with pytest.raises(PolicyLoadError, match=r"text.zip is not a saved SAC model \(a text"):
        load_model("sac", tmp_path / "text.zip")


def test_cli_trains_and_the_agent_evaluates(tmp_path, capsys):
    from baselines.cli import main

    out = tmp_path / "cli_agent"
    assert main(["train", "--algo", "td3", "--timesteps", "150", "--learning-starts", "50",
                 "--eval-every", "150", "--eval-episodes", "1", "--seed", "3", "--out",
                 str(out), "--no-progress"]) == 0
    assert "trained TD3 for" in capsys.readouterr().out
    assert (out / "learning_curve.png").is_file()
    metrics = tmp_path / "metrics.json"
    assert main(["evaluate", "--policy", f"residual:{out}", "--scenario", SCENARIO,
                 "--episodes", "1", "--no-progress", "--json", str(metrics)]) == 0
    assert json.loads(metrics.read_text())["completion_rate"] == 1.0


def test_cli_rejects_bad_options_clearly(tmp_path, capsys, monkeypatch):
    from baselines.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--algo", "dqn", "--timesteps", "10", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "invalid choice: 'dqn' (choose from 'sac', 'td3', 'ppo')" in capsys.readouterr().err
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "tensorboard" else find_spec(name, *a))
    assert main(["train", "--tensorboard", "--timesteps", "10", "--out", str(tmp_path)]) == 2
    assert "pip install tensorboard" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing trained
    missing = tmp_path / "no_such_part.stl"
    assert main(["train", "--workpiece", str(missing), "--timesteps", "10", "--out",
                 str(tmp_path / "run")]) == 2
    assert "the part file does not exist" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # no output folder either


def test_train_refuses_an_earlier_run_unless_overwrite(tmp_path, capsys):
    """A new configuration never mixes with an old run's checkpoints: the folder is refused
    at second 0, and --overwrite clears the old run's files before training."""
    from baselines.cli import main
    from baselines.training import prepare_output_dir

    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "model_50000_steps.zip").write_bytes(b"old")
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["train", "--timesteps", "10", "--out", str(tmp_path)]) == 2
    assert "already holds a training run (checkpoints); pass --overwrite" in \
        capsys.readouterr().err
    prepare_output_dir(tmp_path, overwrite=True)
    assert not (tmp_path / "checkpoints").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine"  # not a run file: kept


def test_importing_the_residual_modules_does_not_import_torch():
    code = ("import sys, baselines.residual, baselines.training, baselines.cli.train; "
            "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_documented_sizes_are_the_layouts():
    """The sizes the module docstring quotes are those of the layouts (no stale literal)."""
    import re

    import baselines.residual as residual
    from surface_finish_env.env import OBSERVATION_SIZE

    doc = residual.__doc__
    assert re.search(r"Box\(-1, 1, \((\d+),\)", doc).group(1) == str(residual.RESIDUAL_ACTION_SIZE)
    assert (re.search(r"Box\(-inf, inf, \((\d+),\)", doc).group(1)
            == str(residual.AGENT_OBSERVATION_SIZE))
    assert f"the env observation ({OBSERVATION_SIZE}," in " ".join(doc.split())
    assert residual.TWIST_SIZE == residual.ResidualSettings().twist_scale.size


@pytest.mark.slow
def test_an_agent_trained_on_another_part_is_evaluated_on_it(tmp_path):
    """``train --workpiece`` trains, evaluates and saves on that part, and the saved agent
    rebuilds its env on it (the sweep's trials and held-out scores go through the same)."""
    from baselines.cli import main

    out = tmp_path / "saddle_agent"
    assert main(["train", "--algo", "sac", "--timesteps", "150", "--learning-starts", "50",
                 "--eval-every", "150", "--eval-episodes", "1", "--workpiece", "saddle",
                 "--out", str(out), "--no-progress"]) == 0
    config = json.loads((out / CONFIG_FILE).read_text())
    assert config["env_options"] == {"robot": "ur10", "workpiece": "saddle"}
    env, _ = load_residual_policy(out, SCENARIO)
    assert env.unwrapped.task.workpiece.name == "saddle"
    log = json.loads((out / "eval_log.json").read_text())
    assert log["training"]["workpiece"] == "saddle"
    env.close()
