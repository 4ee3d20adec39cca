"""Output files: atomic replacement, paths checked up front, strict JSON, file descriptions."""

import json
import os
import resource
import subprocess
import sys

import numpy as np
import pytest

from baselines.files import (
    OutputPathError,
    check_output_path,
    describe_file,
    write_json,
    write_npy,
    write_npz,
    write_with,
)


def test_a_write_cut_short_leaves_the_previous_file(tmp_path):
    """``ulimit -f``: the kernel stops the writer mid-file (SIGXFSZ). The old file survives
    whole and no partial file takes its name."""
    target = tmp_path / "plan.npy"
    old = np.arange(10.0)
    write_npy(target, old)
    code = ("import numpy as np; from baselines.files import write_npy; "
            f"write_npy({str(target)!r}, np.zeros(200_000))")

    def limit():  # 50 KiB per file, as `ulimit -f 50`
        resource.setrlimit(resource.RLIMIT_FSIZE, (50 * 1024, 50 * 1024))

    run = subprocess.run([sys.executable, "-c", code], preexec_fn=limit, capture_output=True)
    assert run.returncode != 0  # the writer was stopped
    np.testing.assert_array_equal(np.load(target), old)


def test_a_failing_writer_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "summary.json"
    with pytest.raises(TypeError):
        write_json(target, {"bad": object()})
    assert list(tmp_path.iterdir()) == []


def test_names_are_written_exactly_as_given(tmp_path):
    """np.save / np.savez append .npy / .npz to a name without it; these do not."""
    write_npz(tmp_path / "plan_noext", a=np.ones(3))
    write_npy(tmp_path / "wp_noext", np.ones(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan_noext", "wp_noext"]
    assert np.load(tmp_path / "plan_noext")["a"].sum() == 3.0


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_written_files_have_the_permissions_open_gives(tmp_path, umask):
    """The temporary file behind an atomic write is created 0600; the result must carry the
    mode a plain ``open`` gives under the user's umask (others could not read a plan made
    for them otherwise)."""
    old = os.umask(umask)
    try:
        with open(tmp_path / "plain", "w"):
            pass
        write_npy(tmp_path / "a.npy", np.ones(2))
        write_with(tmp_path / "b.txt", lambda p: p.write_text("x"))
    finally:
        os.umask(old)
    expected = (tmp_path / "plain").stat().st_mode & 0o777
    assert expected == 0o666 & ~umask
    for name in ("a.npy", "b.txt"):
        assert (tmp_path / name).stat().st_mode & 0o777 == expected


@pytest.mark.parametrize("name, suffixes, message", [
    ("missing/out.npz", (".npz",), "folder .*missing does not exist"),
    ("out.txt", (".npz",), "must end in .npz"),
    (".", (), "is a folder, not a file"),
])
def test_bad_output_paths_are_named(tmp_path, monkeypatch, name, suffixes, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OutputPathError, match=message):
        check_output_path(name, suffixes)


def test_json_has_null_where_a_metric_is_undefined(tmp_path):
    write_json(tmp_path / "m.json", {"force_rmse_N": float("nan"), "x": np.float64(1.5),
                                     "inf": float("inf"), "n": np.int64(3)})
    text = (tmp_path / "m.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"force_rmse_N": None, "x": 1.5, "inf": None, "n": 3}


def test_files_are_described_by_what_they_are(tmp_path):
    cases = {"a.txt": b"hello\n", "e.bin": b"", "z.npz": b"PK\x03\x04rest",
             "p.pkl": b"\x80\x04\x95", "b.bin": b"\xff\xfe\x00\x81"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    np.save(tmp_path / "arr.npy", np.ones(2))
    assert describe_file(tmp_path / "a.txt") == "a text file"
    assert describe_file(tmp_path / "e.bin") == "an empty file"
    assert describe_file(tmp_path / "z.npz").startswith("a zip archive")
    assert describe_file(tmp_path / "p.pkl") == "pickled Python data"
    assert describe_file(tmp_path / "b.bin") == "a binary file"
    assert describe_file(tmp_path / "arr.npy") == "a .npy array"
