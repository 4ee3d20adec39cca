"""Ctrl-C: a command stops with exit status 130 within a second, writes nothing and leaves no
worker process behind. The commands run as a user runs them (a subprocess), and SIGINT is sent
to their whole process group, as a terminal sends it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.cli import EXIT_INTERRUPTED
from planners.parts import default_workpiece
from planners.programs import weave_waypoints
from planners.robot import load_robot

EXIT_WITHIN_S = 1.0
"""The issue's bound on the time from Ctrl-C to the exit."""


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "baselines.cli", *argv], cwd=cwd,
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            start_new_session=True)  # its own group, as a terminal's job


def _wait_for_line(process: subprocess.Popen, marker: str, timeout_s: float) -> list[str]:
    lines, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line:
            break
        lines.append(line)
        if marker in line:
            return lines
    process.kill()
    pytest.fail(f"no line with {marker!r} in {timeout_s} s: {''.join(lines)[-2000:]}")


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                children = (task / "children").read_text().split()
            except OSError:
                continue
            for child in map(int, children):
                if child not in found:
                    found.add(child)
                    todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _interrupt(process: subprocess.Popen, group: bool = True) -> tuple[int, float, str]:
    """SIGINT to the process's group (a terminal's Ctrl-C) or, ``group=False``, to the
    process alone (a supervisor's): its workers then get nothing from outside."""
    t_sent = time.monotonic()
    (os.killpg if group else os.kill)(process.pid, signal.SIGINT)
    code = process.wait(timeout=30)
    waited = time.monotonic() - t_sent
    return code, waited, process.stderr.read()


@pytest.fixture(scope="module")
def blade_waypoints(tmp_path_factory) -> Path:
    robot = load_robot("ur10")
    path = tmp_path_factory.mktemp("wp") / "wp.npy"
    np.save(path, weave_waypoints(robot, 44, default_workpiece("ur10")).q)
    return path


def test_plan_stops_on_ctrl_c_during_the_solve(blade_waypoints, tmp_path):
    """SIGINT inside IPOPT's solve (CasADi reports it as a solver exception): 130, not the
    exit 2 of a failed solve; nothing written."""
    out = tmp_path / "plan.npz"
    process = _start(["plan", "--robot", "ur10", "--waypoints", str(blade_waypoints),
                      "--out", str(out), "--no-jit-cache"], tmp_path)
    _wait_for_line(process, "IPOPT iteration", timeout_s=180)
    code, waited, err = _interrupt(process)
    assert code == EXIT_INTERRUPTED, err
    assert waited < EXIT_WITHIN_S
    assert "interrupted" in err and "IPOPT failed" not in err
    assert not out.exists() and not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc")
def test_finish_stops_its_workers_and_leaves_no_folder(tmp_path):
    """SIGINT to finish alone while the pieces are planned in worker processes: 130 within a
    second, the workers ended by it, neither --out nor its staging folder left."""
    out = tmp_path / "run"
    process = _start(["finish", "--robot", "ur10", "--workpiece", "blade", "--placement", "0.85",
                      "0", "0.05", "--margin", "0.108", "--waypoint-spacing", "0.1",
                      "--intervals-per-stage", "4", "--workers", "2", "--out", str(out)],
                     tmp_path)
    _wait_for_line(process, "[2/4]", timeout_s=180)
    deadline = time.monotonic() + 60
    workers: set[int] = set()
    while time.monotonic() < deadline and len(workers) < 2:  # the pool is up
        workers = _descendants(process.pid)
        time.sleep(0.2)
    assert workers, "no worker process was started"
    time.sleep(1.0)  # inside the workers' solves
    code, waited, err = _interrupt(process, group=False)
    assert code == EXIT_INTERRUPTED, err
    assert waited < EXIT_WITHIN_S
    time.sleep(EXIT_WITHIN_S)
    assert not [pid for pid in workers if _alive(pid)], "worker processes left behind"
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no staging folder either
