"""``baselines.output_folder``: a command's output folder is filled completely or not at all,
and never over files the command did not make."""

from pathlib import Path

import pytest

from baselines.cli import main
from baselines.files import OutputPathError
from baselines.output_folder import OUTPUT_MARKER, check_output_folder, staged_output_folder


def _names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_a_new_folder_appears_only_when_the_block_ends(tmp_path):
    target = tmp_path / "run"
    with staged_output_folder(target, "finish") as stage:
        (stage / "a.txt").write_text("a")
        assert not target.exists()  # nothing in place while the outputs are built
    assert (target / "a.txt").read_text() == "a" and (target / OUTPUT_MARKER).is_file()
    assert _names(tmp_path) == {"run"}  # no staging folder left


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_a_failed_or_interrupted_run_leaves_the_folder_as_it_was(tmp_path, error):
    target = tmp_path / "run"
    with staged_output_folder(target, "finish") as stage:
        (stage / "a.txt").write_text("first")
    with pytest.raises(error), staged_output_folder(target, "finish") as stage:
        (stage / "a.txt").write_text("second")
        (stage / "b.txt").write_text("second")
        raise error
    assert (target / "a.txt").read_text() == "first" and not (target / "b.txt").exists()
    assert _names(tmp_path) == {"run"}


def test_the_commands_own_folder_is_replaced_whole(tmp_path):
    target = tmp_path / "run"
    with staged_output_folder(target, "finish") as stage:
        (stage / "old_only.txt").write_text("old")
    with staged_output_folder(target, "finish") as stage:
        (stage / "new.txt").write_text("new")
    assert _names(target) == {"new.txt", OUTPUT_MARKER}
    assert _names(tmp_path) == {"run"}


def test_a_users_folder_is_refused_and_untouched(tmp_path):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "waypoints.npy").write_text("the user's")
    with pytest.raises(OutputPathError, match="--overwrite"):
        check_output_folder(target, "finish")
    other = tmp_path / "other"
    other.mkdir()
    (other / OUTPUT_MARKER).write_text("surface-finish demo\n")  # another command's
    (other / "x").write_text("x")
    with pytest.raises(OutputPathError, match="did not make"):
        check_output_folder(other, "finish")
    assert (target / "waypoints.npy").read_text() == "the user's"


def test_overwrite_replaces_the_same_names_only(tmp_path):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "waypoints.npy").write_text("the user's")
    (target / "notes.txt").write_text("kept")
    with staged_output_folder(target, "finish", overwrite=True) as stage:
        (stage / "waypoints.npy").write_text("new")
    assert (target / "waypoints.npy").read_text() == "new"
    assert (target / "notes.txt").read_text() == "kept"
    assert not (target / OUTPUT_MARKER).exists()  # still the user's: the next run asks again
    assert _names(tmp_path) == {"mine"}


def test_an_empty_folder_is_taken(tmp_path):
    target = tmp_path / "empty"
    target.mkdir()
    with staged_output_folder(target, "finish") as stage:
        (stage / "a.txt").write_text("a")
    assert _names(target) == {"a.txt", OUTPUT_MARKER}


def test_a_file_in_the_way_and_a_missing_parent_are_named(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputPathError, match="not a folder"):
        check_output_folder(tmp_path / "f", "finish")
    with pytest.raises(OutputPathError, match="does not exist"):
        check_output_folder(tmp_path / "no" / "run", "finish")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc")
def test_an_unwritable_parent_is_named_before_any_work():
    """/proc/self exists and takes no new file, even for root (``os.access`` says yes)."""
    with pytest.raises(OutputPathError, match="not writable"):
        check_output_folder("/proc/self/run", "finish")


def test_finish_refuses_a_users_folder_before_any_work(tmp_path, capsys):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "waypoints.npy").write_bytes(b"the user's")
    assert main(["finish", "--workpiece", "blade", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert "--overwrite" in err and err.count("\n") == 1
    assert (target / "waypoints.npy").read_bytes() == b"the user's"
    assert _names(tmp_path) == {"mine"}


@pytest.mark.parametrize("value", ["2", "0", "nan", "x"])
def test_finish_checks_the_torque_fraction_before_the_program(tmp_path, capsys, value):
    """A setting the planner would refuse is refused by the command line, before any file
    (it used to be found after the waypoints were written)."""
    with pytest.raises(SystemExit) as exit_info:
        main(["finish", "--workpiece", "blade", "--torque-fraction", value,
              "--out", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    assert "--torque-fraction" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
