"""A plan as a program the arm runs: joint positions at the controller's period, as CSV and as
a URScript program that plays them back with ``servoj``.

The rows are samples of the plan's continuous trajectory (eq. 12, the interpolant the env's
tasks are built from) at t = k·T_c, k = 0 … ⌈T_f / T_c⌉, with T_c the control period (1/125 s on
a UR CB3, the env's ``control_rate_hz``): the first row is the first waypoint at rest and, since
the sampler holds the end past T_f, the last row is the last waypoint at rest. A robot that
tracks the rows with its position servo follows the planned joint path; the normal force is the
force controller's job on the arm (the URScript program's ``force_mode`` along the tool axis at
the env's force setpoint), the motion is the plan's.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from planners.cartesian_path import ArcLengthPath
from planners.trajectory import OptimalTrajectory, TrajectorySample, hermite_simpson_sample

CSV_HEADER = "time_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad"
"""The joint program's CSV header (one row per control period)."""

PLAN_KEYS = ("t_grid", "q_grid", "qd_grid", "qdd_grid", "qd_mid", "qdd_mid")
"""What a plan file (``surface-finish plan`` / ``finish``'s ``plan.npz``) must hold to be
sampled by eq. 12."""

SERVOJ_LOOKAHEAD_S = 0.1
"""``servoj`` look-ahead time [s]: UR's range is 0.03-0.2; the middle smooths the playback
without lagging a 125 Hz trajectory by more than a few samples."""

SERVOJ_GAIN = 300
"""``servoj`` proportional gain (UR's range 100-2000): the stiff end is for paths the arm can
follow exactly, which a plan inside its limits is; 300 is UR's default."""

FORCE_MODE_REFRESH_ROWS = 25
"""Rows between two ``force_mode`` calls, which re-aim the compliant axis along the tool's
current z axis (the task frame is fixed in the base between calls)."""

FORCE_MODE_SPEED_LIMIT_MPS = 0.01
"""``force_mode``'s speed limit along the compliant (tool z) axis [m/s]: a touch-down at a few
mm/s, as the reference controller's landing law lands."""


def plan_file_arrays(trajectory: OptimalTrajectory, path: ArcLengthPath, robot: str,
                     dense_per_interval: int = 10) -> dict[str, Any]:
    """What a plan file holds (``surface-finish plan``'s ``--out``, ``finish``'s ``plan.npz``):
    the grid and midpoint arrays (``PLAN_KEYS`` among them, which ``PlanFileTrajectory.load``
    reads back), dense eq. 12 samples at ``dense_per_interval`` per grid interval, the
    Cartesian ``path``'s equal arc-length points [m, world], the robot and v_d [m/s]."""
    dense = trajectory.sample(trajectory.dense_times(dense_per_interval))
    return dict(
        t_grid=trajectory.t_grid, q_grid=trajectory.q_grid, qd_grid=trajectory.qd_grid,
        qdd_grid=trajectory.qdd_grid, tau_grid=trajectory.tau_grid, q_mid=trajectory.q_mid,
        qd_mid=trajectory.qd_mid, qdd_mid=trajectory.qdd_mid,
        waypoint_index=trajectory.waypoint_index,
        speed_constrained=trajectory.speed_constrained, t_dense=dense.t, q_dense=dense.q,
        qd_dense=dense.qd, qdd_dense=dense.qdd,
        path_points=path.position(path.position_spline.x), robot=robot,
        speed_mps=trajectory.speed_mps)


class SampledTrajectory(Protocol):
    """What the exporter samples: an ``OptimalTrajectory`` or a ``PlanFileTrajectory``."""

    @property
    def duration_s(self) -> float: ...

    def sample(self, t: np.ndarray | float) -> TrajectorySample: ...


class PlanFileError(ValueError):
    """A plan file that cannot be read or lacks what eq. 12 needs (named, with the key)."""


@dataclass(frozen=True)
class PlanFileTrajectory:
    """The continuous trajectory of a plan file (eq. 12 on its grid), world frame, SI."""

    t_grid: np.ndarray  # (K,) [s]
    q_grid: np.ndarray  # (K, nq) [rad]
    qd_grid: np.ndarray  # (K, nq) [rad/s]
    qdd_grid: np.ndarray  # (K, nq) [rad/s^2]
    qd_mid: np.ndarray  # (K-1, nq) [rad/s]
    qdd_mid: np.ndarray  # (K-1, nq) [rad/s^2]
    robot: str = ""
    speed_mps: float = float("nan")

    @property
    def duration_s(self) -> float:
        return float(self.t_grid[-1])

    def sample(self, t: np.ndarray | float) -> TrajectorySample:
        return hermite_simpson_sample(self.t_grid, self.q_grid, self.qd_grid, self.qdd_grid,
                                      self.qd_mid, self.qdd_mid, t)

    @classmethod
    def load(cls, path: str | Path) -> PlanFileTrajectory:
        """Read a plan ``.npz``; ``PlanFileError`` naming the file and the missing key."""
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [key for key in PLAN_KEYS if key not in data]
                if missing:
                    raise PlanFileError(
                        f"plan {path} lacks {', '.join(missing)} (written by a version before "
                        "the export; plan it again with surface-finish plan)")
                arrays = {key: np.asarray(data[key], dtype=float) for key in PLAN_KEYS}
                robot = str(data["robot"]) if "robot" in data else ""
                speed = float(data["speed_mps"]) if "speed_mps" in data else float("nan")
        except (OSError, ValueError) as exc:
            if isinstance(exc, PlanFileError):
                raise
            raise PlanFileError(f"cannot read plan {path}: {exc}") from exc
        k = arrays["t_grid"].size
        if (arrays["t_grid"].ndim != 1 or k < 2 or np.any(np.diff(arrays["t_grid"]) <= 0)
                or any(arrays[n].shape[0] != k for n in ("q_grid", "qd_grid", "qdd_grid"))
                or any(arrays[n].shape[0] != k - 1 for n in ("qd_mid", "qdd_mid"))
                or not all(np.isfinite(a).all() for a in arrays.values())):
            raise PlanFileError(f"plan {path}: inconsistent or non-finite grid arrays")
        return cls(**arrays, robot=robot, speed_mps=speed)


@dataclass(frozen=True)
class JointProgram:
    """Joint positions at the control period: ``time_s`` (R,) [s], ``q_rad`` (R, nq)."""

    time_s: np.ndarray
    q_rad: np.ndarray
    control_period_s: float

    @property
    def joint_velocity_rad_s(self) -> np.ndarray:
        """(R-1, nq) the velocity a position servo commands between rows [rad/s]."""
        return np.diff(self.q_rad, axis=0) / self.control_period_s


def sample_joint_program(trajectory: SampledTrajectory, control_period_s: float) -> JointProgram:
    """Rows at t = k·T_c, k = 0 … ⌈T_f / T_c⌉ (module docstring)."""
    if not (math.isfinite(control_period_s) and control_period_s > 0.0):
        raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
    count = math.ceil(trajectory.duration_s / control_period_s - 1e-9) + 1
    t = np.arange(count) * control_period_s
    return JointProgram(t, trajectory.sample(t).q, float(control_period_s))


def joint_program_csv(program: JointProgram) -> str:
    """``CSV_HEADER`` and one row per control period; times to the µs, angles to 1e-9 rad."""
    buffer = io.StringIO()
    buffer.write(CSV_HEADER + "\n")
    rows = np.column_stack([program.time_s, program.q_rad])
    np.savetxt(buffer, rows, delimiter=",", fmt=["%.6f"] + ["%.9f"] * program.q_rad.shape[1])
    return buffer.getvalue()


def urscript_program(program: JointProgram, force_target_N: float, *, name: str = "plan",
                     robot: str = "", speed_mps: float = float("nan")) -> str:
    """A URScript program: ``movej`` to the first row, then ``servoj`` through every row at the
    control period inside ``force_mode`` (``force_target_N`` along the tool z axis, the
    pad's pressing direction; ``USE_FORCE_MODE = False`` in the program plays the motion
    alone, e.g. in the air for a dry run)."""
    period = program.control_period_s
    lines = [
        f"# surface-finish robot program: {name}" + (f" ({robot})" if robot else ""),
        f"# {len(program.time_s)} joint targets at {1.0 / period:g} Hz (servoj), "
        f"{program.time_s[-1]:.3f} s" + (f", v_d {speed_mps:.4f} m/s on the passes"
                                         if math.isfinite(speed_mps) else ""),
        f"# force: {force_target_N:g} N along the tool z axis (force_mode, re-aimed every "
        f"{FORCE_MODE_REFRESH_ROWS} targets); zero the F/T sensor off the part first",
        "def surface_finish_program():",
        "  USE_FORCE_MODE = True",
        f"  movej({_joints(program.q_rad[0])}, a=0.5, v=0.2)",
        "  if USE_FORCE_MODE:",
        "    zero_ftsensor()",
        "  end",
    ]
    force = (f"    force_mode(get_actual_tcp_pose(), [0, 0, 1, 0, 0, 0], "
             f"[0, 0, {force_target_N:g}, 0, 0, 0], 2, "
             f"[0.1, 0.1, {FORCE_MODE_SPEED_LIMIT_MPS:g}, 0.17, 0.17, 0.17])")
    for i, q in enumerate(program.q_rad):
        if i % FORCE_MODE_REFRESH_ROWS == 0:
            lines += ["  if USE_FORCE_MODE:", force, "  end"]
        lines.append(f"  servoj({_joints(q)}, t={period:g}, lookahead_time="
                     f"{SERVOJ_LOOKAHEAD_S:g}, gain={SERVOJ_GAIN})")
    lines += ["  if USE_FORCE_MODE:", "    end_force_mode()", "  end", "  stopj(2.0)", "end",
              "surface_finish_program()", ""]
    return "\n".join(lines)


def _joints(q: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.9f}" for v in q) + "]"


def write_robot_program(folder: Path, trajectory: SampledTrajectory, robot: str,
                        name: str) -> None:
    """``trajectory.csv`` and ``program.script`` (URScript) of ``trajectory`` in ``folder``,
    at the env's control period and force setpoint (``SetupConfig``'s defaults), each
    written atomically."""
    from baselines.files import write_text
    from surface_finish_env.config import SetupConfig

    setup = SetupConfig()
    program = sample_joint_program(trajectory, 1.0 / setup.control_rate_hz)
    write_text(Path(folder) / "trajectory.csv", joint_program_csv(program))
    write_text(Path(folder) / "program.script", urscript_program(
        program, setup.force_target_N, name=name, robot=robot,
        speed_mps=float(getattr(trajectory, "speed_mps", float("nan")))))
