"""Bad input named in one line before any work: negative seeds, output folders that refuse new
files (a pseudo or read-only file system, where root passes ``os.access``), truncated and
non-finite mesh files, wrong action shapes, env options given as strings, and ``train --out``
under folders that do not exist yet."""

import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from baselines.cli import main
from baselines.files import (
    OutputPathError,
    check_output_dir,
    check_output_path,
    check_writable_folder,
    claim_output_dir,
)
from planners.parts import NonFiniteDataError, UnreadableWorkpieceFileError, load_surface
from surface_finish_env.config import RandomizationConfig, SensingConfig, SetupConfig
from surface_finish_env.env import SurfaceFinishEnv, checked_action

SECONDS_BEFORE_ANY_WORK = 15.0
"""A bad input is named in this time at most: no episode, solve or training runs."""


def _refuses_new_files(folder: str) -> bool:
    if not os.path.isdir(folder):
        return False
    try:
        fd, probe = tempfile.mkstemp(dir=folder)
    except OSError:
        return True
    os.close(fd)
    os.unlink(probe)
    return False


UNWRITABLE = next((f for f in ("/sys/kernel", "/proc/self", "/proc") if _refuses_new_files(f)),
                  None)
"""A folder that exists and takes no new file, whoever runs the tests (root included)."""

needs_unwritable = pytest.mark.skipif(UNWRITABLE is None,
                                      reason="no /sys or /proc folder to try writing to")


class _WorkStarted(Exception):
    """Raised by the stand-ins for the expensive steps: the check came too late."""


@pytest.fixture
def no_work(monkeypatch):
    """The expensive first steps (loading a robot or a policy, training, a sweep) replaced by
    stubs that raise ``_WorkStarted``: a bad input that slips through fails the test at once
    instead of running episodes, solves or a training."""
    import baselines.policy_loading
    import baselines.sweep
    import baselines.training
    import planners.robot

    def started(*args, **kwargs):
        raise _WorkStarted

    for module, name in ((baselines.policy_loading, "load_policy"), (planners.robot, "load_robot"),
                         (baselines.training, "train"), (baselines.sweep, "run_sweep")):
        monkeypatch.setattr(module, name, started)


def _named_at_once(argv, capsys, *words):
    """Run the CLI; assert exit 2, one line naming ``words``, no traceback, within
    ``SECONDS_BEFORE_ANY_WORK``; return the line."""
    start = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - start < SECONDS_BEFORE_ANY_WORK
    err = capsys.readouterr().err
    assert err.startswith(f"surface-finish {argv[0]}: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, err
    return err


# -- seeds -------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, flag", [
    (["evaluate", "--seed", "-1"], "--seed"),
    (["train", "--seed", "-1", "--out", "run"], "--seed"),
    (["sweep", "--seeds", "0", "-2", "--out", "sweep"], "--seeds"),
    (["sweep", "--heldout-seed", "-5", "--out", "sweep"], "--heldout-seed"),
])
def test_a_negative_seed_is_a_named_error(argv, flag, capsys, tmp_path, monkeypatch, no_work):
    monkeypatch.chdir(tmp_path)
    _named_at_once(argv, capsys, f"{flag} must be >= 0", "got -")
    assert not any(tmp_path.iterdir())


# -- output folders that take no new file ------------------------------------------------------

@needs_unwritable
def test_an_unwritable_folder_is_refused_for_files_and_folders():
    with pytest.raises(OutputPathError, match=f"--json {UNWRITABLE}/m.json: folder "
                                              f"{UNWRITABLE} is not writable"):
        check_output_path(f"{UNWRITABLE}/m.json", (".json",), what="--json")
    with pytest.raises(OutputPathError, match="is not writable"):
        check_output_dir(UNWRITABLE, what="--plots")  # exists: files go into it
    with pytest.raises(OutputPathError, match=f"folder {UNWRITABLE} is not writable"):
        check_output_dir(f"{UNWRITABLE}/new_figs", what="--plots")  # made in its parent
    with pytest.raises(OutputPathError, match=f"folder {UNWRITABLE} is not writable"):
        check_output_dir(f"{UNWRITABLE}/a/b", what="--out", parents=True)
    with pytest.raises(OutputPathError, match="is not writable"):
        check_writable_folder(UNWRITABLE, "--out")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only-mode folder")
def test_a_folder_without_write_permission_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match="permission denied"):
            check_output_path(locked / "w.npy", (".npy",), what="--out")
    finally:
        locked.chmod(0o700)


def test_the_write_probe_leaves_nothing_behind(tmp_path):
    check_output_path(tmp_path / "m.json", (".json",))
    check_output_dir(tmp_path / "figs")
    check_output_dir(tmp_path)
    assert not any(tmp_path.iterdir())


@needs_unwritable
@pytest.mark.parametrize("argv, flag", [
    (["evaluate", "--json", "{U}/m.json"], "--json"),
    (["evaluate", "--plots", "{U}/figs"], "--plots"),
    (["evaluate", "--plots", "{U}"], "--plots"),
    (["evaluate", "--video", "{U}/v.mp4"], "video"),
    (["waypoints", "--out", "{U}/w.npy"], "--out"),
    (["finish", "--out", "ok", "--json", "{U}/f.json"], "--json"),
    (["train", "--out", "{U}/run"], "--out"),
])
def test_outputs_into_an_unwritable_folder_fail_before_any_work(argv, flag, capsys, tmp_path,
                                                                monkeypatch, no_work):
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("{U}", UNWRITABLE) for a in argv]
    _named_at_once(argv, capsys, flag, f"{UNWRITABLE} is not writable")
    assert not any(tmp_path.iterdir())  # nothing written


# -- train --out in folders still to be made ---------------------------------------------------

def test_claim_output_dir_makes_missing_parents(tmp_path):
    out = claim_output_dir(tmp_path / "runs" / "a" / "sac", ("model.zip",), "a training run")
    assert out.is_dir()


def test_claim_output_dir_still_refuses_an_earlier_run(tmp_path):
    (tmp_path / "model.zip").write_bytes(b"")
    with pytest.raises(OutputPathError, match="already holds a training run"):
        claim_output_dir(tmp_path, ("model.zip",), "a training run")


def test_check_output_dir_refuses_a_file_on_the_way(tmp_path):
    (tmp_path / "runs").write_text("not a folder")
    with pytest.raises(OutputPathError, match="is a file, not a folder"):
        check_output_dir(tmp_path / "runs" / "sac", parents=True)
    with pytest.raises(OutputPathError, match="does not exist"):  # without parents: as before
        check_output_dir(tmp_path / "new" / "sac")


class _TrainingStarted(Exception):
    pass


def test_train_out_under_missing_folders_gets_to_training(tmp_path, monkeypatch):
    """The README's ``train --out runs/sac`` on a fresh clone: ``runs/`` is made; training
    itself is replaced by a stub that stops the command."""
    import baselines.training

    def started(settings, residual, out_dir):
        assert Path(out_dir).is_dir()
        raise _TrainingStarted

    monkeypatch.setattr(baselines.training, "train", started)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(_TrainingStarted):
        main(["train", "--out", "runs/a/sac", "--no-progress"])
    assert (tmp_path / "runs" / "a" / "sac").is_dir()


# -- mesh files --------------------------------------------------------------------------------

def _box(tmp_path: Path, name: str, vertices=None) -> Path:
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.05))
    if vertices is not None:
        box = trimesh.Trimesh(vertices, box.faces, process=False)
    path = tmp_path / name
    box.export(path)
    return path


def test_a_truncated_binary_stl_is_named_truncated(tmp_path):
    path = _box(tmp_path, "box.stl")
    data = path.read_bytes()
    path.write_bytes(data[:len(data) - 30])  # the last triangle cut short
    with pytest.raises(UnreadableWorkpieceFileError, match="box.stl: truncated or corrupt "
                                                           "binary STL") as error:
        load_surface(path)
    assert "reshape" not in str(error.value)


def test_an_ascii_stl_facet_missing_a_vertex_is_named_corrupt(tmp_path):
    path = tmp_path / "box.stl"
    lines = trimesh.creation.box(extents=(0.2, 0.2, 0.05)).export(
        file_type="stl_ascii").splitlines()
    first_vertex = next(i for i, line in enumerate(lines) if "vertex" in line)
    path.write_text("\n".join(lines[:first_vertex] + lines[first_vertex + 1:]))
    with pytest.raises(UnreadableWorkpieceFileError, match="box.stl: .*truncated or corrupt"):
        load_surface(path)


def test_a_truncated_stl_is_one_line_in_the_cli(tmp_path, capsys, monkeypatch):
    path = _box(tmp_path, "part.stl")
    path.write_bytes(path.read_bytes()[:200])
    monkeypatch.chdir(tmp_path)
    err = _named_at_once(["waypoints", "--workpiece", "part.stl", "--out", "w.npy"], capsys,
                         "part.stl", "truncated")
    assert "reshape" not in err
    assert not (tmp_path / "w.npy").exists()


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_a_mesh_with_a_nan_vertex_is_refused(tmp_path, suffix):
    vertices = trimesh.creation.box(extents=(0.2, 0.2, 0.05)).vertices.copy()
    vertices[0, 0] = np.nan
    path = _box(tmp_path, f"nan{suffix}", vertices)
    with pytest.raises(NonFiniteDataError, match=f"nan\\{suffix}: .* NaN or infinite"):
        load_surface(path)


def test_a_nan_mesh_is_one_line_in_the_cli(tmp_path, capsys, monkeypatch):
    vertices = trimesh.creation.box(extents=(0.2, 0.2, 0.05)).vertices.copy()
    vertices[3, 2] = np.inf
    _box(tmp_path, "inf.obj", vertices)
    monkeypatch.chdir(tmp_path)
    _named_at_once(["waypoints", "--workpiece", "inf.obj", "--out", "w.npy"], capsys,
                   "inf.obj", "NaN or infinite")
    assert not (tmp_path / "w.npy").exists()


# -- the env -----------------------------------------------------------------------------------

@pytest.mark.parametrize("action, got", [
    (np.zeros(5), "got shape (5,)"),
    (np.zeros((2, 3)), "got shape (2, 3)"),
    (np.zeros(7, dtype=np.float32), "got shape (7,)"),
    ("abc", "got 'abc'"),
])
def test_a_wrong_action_names_the_expected_shape(action, got):
    with pytest.raises(ValueError, match="action must") as error:
        checked_action(action)
    assert "(6,)" in str(error.value) and got in str(error.value)


def test_step_with_a_wrong_action_leaves_the_env_unstepped():
    env = SurfaceFinishEnv()
    try:
        env.reset(seed=0)
        t = env.data.time
        with pytest.raises(ValueError, match=r"action must have shape \(6,\).*got shape \(5,\)"):
            env.step(np.zeros(5))
        assert env.data.time == t
        with pytest.raises(ValueError, match="action must be finite"):  # as before
            env.step(np.full(6, np.nan))
        env.step(np.zeros((1, 6)))  # one row of six: still taken
    finally:
        env.close()


@pytest.mark.parametrize("options, name, expects", [
    ({"placement": "0.8 0 0"}, "placement", "3 (x y z [m]) or 6"),
    ({"placement": "0.8"}, "placement", "3 (x y z [m]) or 6"),
    ({"placement": [[0.8, 0.0, 0.0]]}, "placement", "3 (x y z [m]) or 6"),
    ({"approach": "0 0 1"}, "approach", "3 numbers"),
])
def test_setup_sequences_given_as_strings_are_named(options, name, expects):
    with pytest.raises(ValueError, match=name) as error:
        SetupConfig(**options)
    assert expects in str(error.value)


@pytest.mark.parametrize("cls, options", [
    (SensingConfig, {"force_bias_N": "1 2"}),
    (SensingConfig, {"force_sensor_lag_s": "0.01"}),
    (RandomizationConfig, {"registration_translation_m": "0.01"}),
    (RandomizationConfig, {"registration_rotation_rad": "0 0 0.1"}),
    (RandomizationConfig, {"pad_stiffness_range_N_per_m": "1000 2000"}),
    (RandomizationConfig, {"friction_coefficient_range": "0.5 0.8"}),
    (RandomizationConfig, {"soft_region_count": "12"}),
    (RandomizationConfig, {"soft_region_stiffness_factor": "0.3 0.7"}),
])
def test_range_fields_given_as_strings_are_named(cls, options):
    (name,) = options
    with pytest.raises(ValueError, match=f"{name} must be .*got the string"):
        cls(**options)


def test_the_env_names_placement_and_config():
    import gymnasium as gym

    import surface_finish_env  # noqa: F401  (registers SurfaceFinish-v1)

    with pytest.raises(ValueError, match="placement must be 3 .* or 6 .*got the string"):
        gym.make("SurfaceFinish-v1", placement="0.8 0 0")
    with pytest.raises(TypeError, match="config must be an EnvConfig.*got str 'abc'"):
        gym.make("SurfaceFinish-v1", config="abc")
