"""The env's settings, in a few validated groups, each field with its unit and meaning.

``EnvConfig`` holds one frozen dataclass per concern: the robot, part and task
(``SetupConfig``), the force sensor (``SensingConfig``), the world's deviations from the plan
drawn per episode (``RandomizationConfig``), the reward (``RewardConfig``), the episode end
(``TerminationConfig``), and the physics of the pad contact and the tool
(``surface_finish_env.mjcf.ContactParameters``, ``planners.robot.ToolSpec``). Every field
name is unique across the groups, so a flat keyword (``gymnasium.make(...,
force_noise_std_N=0.2)``) names exactly one field: ``EnvConfig.with_overrides``. The defaults
live here only; the env's docstring table, the README and the scenarios read them from here.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from planners.parts import DEFAULT_PART, Workpiece
from planners.programs import RasterPattern
from planners.robot import ROBOT_URDFS, ToolSpec
from surface_finish_env.mjcf import ContactParameters

TASKS = ("planned", "planned-waypoint-curve", "waypoint-curve")
"""Named tasks: the paper's pipeline, the optimizer's own Cartesian path at its v_d
(``planned``; on a part planned on the fly, without the curvature bound, its waypoint curve:
``PlannedTaskData.default_path_source``); the same plan's waypoint curve at that v_d
(``planned-waypoint-curve``, see ``surface_finish_env.planned_task``); the waypoint curve at
``path_speed_mps`` without planning (``waypoint-curve``). The waypoint curve is the arc-length
path through the waypoints' TCP positions (``task.waypoint_curve_path``)."""

RENAMED_TASKS = {"planned-waypoints": "planned-waypoint-curve", "spline": "waypoint-curve"}
"""Task names of SurfaceFinish-v0, refused by name in v1 (one name per idea)."""


def setting(default: Any, doc: str) -> Any:
    """A dataclass field with its default and a one-line description (unit in brackets)."""
    if isinstance(default, (list, dict)):
        raise TypeError("mutable defaults are not allowed")
    return field(default=default, metadata={"doc": doc})


def _positive(owner: object, *names: str) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _nonnegative(owner: object, *names: str) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def as_numbers(name: str, value: Any, expects: str) -> np.ndarray:
    """``value`` as a float array; ``ValueError`` naming ``name`` and what it ``expects`` if
    it is text (a string is no sequence of numbers here, "0.8 0 0" nor "0.8") or holds
    anything but numbers."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be {expects}, got the string {value!r}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {expects}, got {value!r}") from exc


def per_axis(name: str, value: float | tuple[float, float, float]) -> np.ndarray:
    """A bound given as one number for all three axes or one per axis, as (3,) >= 0;
    ``ValueError`` naming ``name`` otherwise."""
    expects = "a number or one per axis"
    arr = as_numbers(name, value, expects)
    try:
        arr = np.broadcast_to(arr, (3,)).copy()
    except ValueError as exc:
        raise ValueError(f"{name} must be {expects}, got {value!r}") from exc
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0.0)):
        raise ValueError(f"{name} must be >= 0 (a number or one per axis), got {value!r}")
    return arr


def value_range(name: str, value: float | tuple[float, float]) -> tuple[float, float]:
    """A non-negative value or (low, high) range as (low, high): a number v means [v, v];
    ``ValueError`` naming ``name`` otherwise."""
    arr = as_numbers(name, value, "v >= 0 or (low, high) with 0 <= low <= high").reshape(-1)
    if arr.size == 1:
        arr = np.array([arr[0], arr[0]])
    if arr.size != 2 or not np.all(np.isfinite(arr)) or arr[0] < 0.0 or arr[0] > arr[1]:
        raise ValueError(f"{name} must be v >= 0 or (low, high) with 0 <= low <= high, "
                         f"got {value!r}")
    return float(arr[0]), float(arr[1])


def bias_range(value: float | tuple[float, float]) -> tuple[float, float]:
    """``force_bias_N`` as (low, high): b means [-b, b]; ``ValueError`` naming it otherwise."""
    arr = as_numbers("force_bias_N", value, "b >= 0 or (low, high)").reshape(-1)
    if arr.size == 1:
        arr = np.array([-abs(arr[0]), abs(arr[0])])
    if arr.size != 2 or not np.all(np.isfinite(arr)) or arr[0] > arr[1]:
        raise ValueError(f"force_bias_N must be b >= 0 or (low, high), got {value!r}")
    return float(arr[0]), float(arr[1])


PLACEMENT_EXPECTS = ("3 (x y z [m]) or 6 (x y z [m] rx ry rz [rad]) finite numbers in a "
                     "sequence")
"""What ``placement`` holds, for its error messages."""


def check_placement(placement: Any) -> None:
    """``ValueError`` naming ``placement`` unless it is a sequence of 3 or 6 finite numbers
    (a string, "0.8 0 0", is not)."""
    values = as_numbers("placement", placement, PLACEMENT_EXPECTS)
    if values.ndim != 1 or values.size not in (3, 6) or not np.all(np.isfinite(values)):
        raise ValueError(f"placement must be {PLACEMENT_EXPECTS}, got {placement!r}")


@dataclass(frozen=True)
class SetupConfig:
    """What to do, on which part, with which robot, at which rates."""

    robot: str = setting("ur10", "robot: one of planners.robot.ROBOT_URDFS")
    workpiece: str | Path | Workpiece = setting(
        DEFAULT_PART, "the part: a built-in name, a mesh/scan/height-grid file, or a Workpiece")
    placement: tuple[float, ...] | None = setting(
        None, "part frame in the robot base frame: (x, y, z) [m] or (x, y, z, rx, ry, rz) "
              "[m, rad]; None: the robot's default placement")
    units: str = setting("m", "length unit of a part file: m or mm")
    approach: tuple[float, float, float] = setting(
        (0.0, 0.0, 1.0), "approach direction in the part frame (the finishing side faces it)")
    grid_spacing_m: float | None = setting(
        None, "node spacing of a .npy height grid [m] (a .npz grid carries its axes)")
    task: Any = setting("planned", "the path: one of TASKS, a saved plan (.npz) or a "
                                   "FinishingTask")
    path_speed_mps: float = setting(0.1, "tool speed of the 'waypoint-curve' task [m/s]")
    force_target_N: float = setting(10.0, "normal force to hold, f_d [N]")
    control_rate_hz: float = setting(125.0, "control rate (a UR CB3 controller) [Hz]")
    physics_timestep_s: float = setting(
        0.001, "physics timestep [s]; the control period must be a whole multiple")

    def __post_init__(self) -> None:
        if self.robot not in ROBOT_URDFS:
            raise ValueError(f"unknown robot {self.robot!r}; valid robots: {sorted(ROBOT_URDFS)}")
        if self.units not in ("m", "mm"):
            raise ValueError(f"units must be 'm' or 'mm', got {self.units!r}")
        if self.placement is not None:
            check_placement(self.placement)
        as_numbers("approach", self.approach,
                "a sequence of 3 numbers (a direction in the part frame)")
        if isinstance(self.task, str) and self.task in RENAMED_TASKS:
            raise ValueError(f"task {self.task!r} is named {RENAMED_TASKS[self.task]!r} since "
                             "SurfaceFinish-v1")
        if isinstance(self.task, str) and self.task not in TASKS \
                and not self.task.endswith(".npz"):
            raise ValueError(f"unknown task {self.task!r}; valid tasks: {list(TASKS)}, a saved "
                             "plan (.npz) or a FinishingTask")
        _positive(self, "path_speed_mps", "force_target_N", "control_rate_hz",
                  "physics_timestep_s")
        if self.grid_spacing_m is not None:
            _positive(self, "grid_spacing_m")
        if self.frame_skip < 1 or abs(self.frame_skip * self.physics_timestep_s
                                      * self.control_rate_hz - 1.0) > 1e-9:
            raise ValueError(f"control period 1/{self.control_rate_hz} Hz must be a whole "
                             f"multiple of the physics timestep {self.physics_timestep_s} s")

    @property
    def frame_skip(self) -> int:
        """Physics steps per control step."""
        return int(round(1.0 / (self.control_rate_hz * self.physics_timestep_s)))


@dataclass(frozen=True)
class SensingConfig:
    """The flange F/T sensor as the robot reads it (the env's metrics use the true force)."""

    force_noise_std_N: float = setting(0.0, "white noise on the sensor, per physics step [N]")
    force_bias_N: float | tuple[float, float] = setting(
        0.0, "sensor bias drawn per episode in [-b, b] or [low, high] [N]")
    force_sensor_lag_s: float | tuple[float, float] = setting(
        0.0, "first-order lag of the sensor signal, or drawn per episode in [low, high] [s]")
    force_filter_hz: float = setting(
        70.0, "2nd-order Butterworth low-pass of the reading (the paper's 70 Hz) [Hz]")

    def __post_init__(self) -> None:
        _nonnegative(self, "force_noise_std_N")
        _positive(self, "force_filter_hz")
        bias_range(self.force_bias_N)
        value_range("force_sensor_lag_s", self.force_sensor_lag_s)


@dataclass(frozen=True)
class RandomizationConfig:
    """Deviations of the world from the plan, drawn from ``env.np_random`` at reset."""

    start_offset_m: float = setting(0.0, "lift of the start pose along the surface normal [m]")
    registration_translation_m: float | tuple[float, float, float] = setting(
        0.0, "part shift drawn uniformly in [-r, r] per axis (world) [m]")
    registration_rotation_rad: float | tuple[float, float, float] = setting(
        0.0, "part rotation drawn uniformly in [-r, r] per axis (x-y-z angles) [rad]")
    pad_stiffness_range_N_per_m: tuple[float, float] | None = setting(
        None, "pad stiffness drawn per episode in [low, high] [N/m]; None: the tool's")
    lift_off_at_progress: float | None = setting(
        None, "disturbance: lift the tool off the part once progress passes this [-]")
    lift_off_height_m: float = setting(0.01, "how far the disturbance lifts the tool [m]")
    lift_off_duration_s: float = setting(0.2, "over this time [s]")
    friction_coefficient_range: tuple[float, float] | None = setting(
        None, "pad-part friction μ drawn per episode in [low, high] [-]; None: the contact's")
    soft_region_count: tuple[int, int] = setting(
        (0, 0), "number of softer regions on the part, drawn per episode in [low, high]")
    soft_region_radius_m: float = setting(
        0.03, "radius of a softer region (Gaussian: stiffness factor f at its centre) [m]")
    soft_region_stiffness_factor: tuple[float, float] = setting(
        (0.3, 0.7), "contact stiffness at a soft region's centre / elsewhere, drawn per "
                    "region in [low, high] [-]")

    def __post_init__(self) -> None:
        _nonnegative(self, "start_offset_m")
        _positive(self, "soft_region_radius_m")
        if self.friction_coefficient_range is not None:
            value_range("friction_coefficient_range", self.friction_coefficient_range)
        lo, hi = value_range("soft_region_count", self.soft_region_count)
        if lo != int(lo) or hi != int(hi):
            raise ValueError(f"soft_region_count must be whole numbers, got "
                             f"{self.soft_region_count!r}")
        lo, hi = value_range("soft_region_stiffness_factor", self.soft_region_stiffness_factor)
        if not 0.0 < lo <= hi <= 1.0:
            raise ValueError("soft_region_stiffness_factor must lie in (0, 1], got "
                             f"{self.soft_region_stiffness_factor!r}")
        _positive(self, "lift_off_height_m", "lift_off_duration_s")
        per_axis("registration_translation_m", self.registration_translation_m)
        per_axis("registration_rotation_rad", self.registration_rotation_rad)
        if self.pad_stiffness_range_N_per_m is not None:
            pad = as_numbers("pad_stiffness_range_N_per_m", self.pad_stiffness_range_N_per_m,
                          "(low, high) [N/m]").reshape(-1)
            lo, hi = (float(v) for v in pad) if pad.size == 2 else (math.nan, math.nan)
            if not (0.0 < lo <= hi and math.isfinite(hi)):
                raise ValueError("pad_stiffness_range_N_per_m must be (low, high) with "
                                 f"0 < low <= high, got {self.pad_stiffness_range_N_per_m}")
        if self.lift_off_at_progress is not None and not 0.0 < self.lift_off_at_progress < 1.0:
            raise ValueError(
                f"lift_off_at_progress must lie in (0, 1), got {self.lift_off_at_progress}")


@dataclass(frozen=True)
class RewardConfig:
    """``reward = Σ -weight · min(x², 10)`` over the terms, x a normalized error."""

    force_weight: float = setting(1.0, "weight of ((f - f_d) / f_d)², f the true force "
                                       "through the 70 Hz filter [-]")
    path_weight: float = setting(1.0, "weight of (path error / path_error_scale_m)² [-]")
    speed_weight: float = setting(0.5, "weight of ((path speed - v_d) / v_d)² [-]")
    alignment_weight: float = setting(
        0.5, "weight of (tool-axis angle to the normal / alignment_scale_rad)² [-]")
    smoothness_weight: float = setting(0.1, "weight of |action - previous action|² [-]")
    path_error_scale_m: float = setting(0.002, "path error of a unit penalty [m]")
    alignment_scale_rad: float = setting(0.05, "tool-axis angle of a unit penalty [rad]")
    removal_uniformity_weight: float = setting(
        0.0, "weight of the step's rise of the removal map's depth CoV over the region (an "
             "episode's terms sum to -weight x the final CoV); > 0 turns track_removal on [-]")
    track_removal: bool = setting(
        False, "accumulate the Preston removal map over the part (env.removal_map; "
               "info['removed_volume_m3'] of the step, info['removal_depth_cov'])")
    removal_margin_m: float = setting(
        RasterPattern().margin_m, "the removal map's region: the part's footprint inset by "
                                  "this plus the contact-spot radius (as raster programs) [m]")

    def __post_init__(self) -> None:
        _nonnegative(self, "force_weight", "path_weight", "speed_weight", "alignment_weight",
                     "smoothness_weight", "removal_uniformity_weight", "removal_margin_m")
        _positive(self, "path_error_scale_m", "alignment_scale_rad")
        if not isinstance(self.track_removal, bool):
            raise ValueError(f"track_removal must be a bool, got {self.track_removal!r}")

    @property
    def weights(self) -> dict[str, float]:
        """Weight of each reward term, by term name."""
        return {"force": self.force_weight, "path": self.path_weight,
                "speed": self.speed_weight, "alignment": self.alignment_weight,
                "smoothness": self.smoothness_weight,
                "removal_uniformity": self.removal_uniformity_weight}


@dataclass(frozen=True)
class TerminationConfig:
    """When an episode ends, and what counts as a completed path."""

    max_force_N: float = setting(50.0, "contact force that ends the episode [N]")
    max_off_contact_s: float = setting(5.0, "time off the part that ends the episode [s]")
    max_path_error_m: float = setting(
        0.025, "pad-tip distance from the path that ends it as 'left_path' [m]")
    completion_path_error_m: float = setting(
        0.01, "path error under which a stretch of path counts as finished [m]")
    completion_contact_fraction: float = setting(
        0.8, "share of the path's length to be finished (in contact, on the path) for "
             "'path_completed' [-]")
    landing_debounce_s: float = setting(
        0.02, "a touch-down counts as a landing after this long off the part [s]")
    time_limit_s: float | None = setting(
        None, "truncation [s]; None: 1.5 x the path duration + 10 s")

    def __post_init__(self) -> None:
        _positive(self, "max_force_N", "max_off_contact_s", "max_path_error_m",
                  "completion_path_error_m")
        _nonnegative(self, "landing_debounce_s")
        if self.time_limit_s is not None:
            _positive(self, "time_limit_s")
        if not 0.0 < self.completion_contact_fraction <= 1.0:
            raise ValueError("completion_contact_fraction must lie in (0, 1], got "
                             f"{self.completion_contact_fraction!r}")
        if self.completion_path_error_m > self.max_path_error_m:
            raise ValueError(f"completion_path_error_m {self.completion_path_error_m} m must not "
                             f"exceed max_path_error_m {self.max_path_error_m} m")


GROUPS: dict[str, type] = {
    "setup": SetupConfig,
    "sensing": SensingConfig,
    "randomization": RandomizationConfig,
    "reward": RewardConfig,
    "termination": TerminationConfig,
    "contact": ContactParameters,
    "tool": ToolSpec,
}
"""The groups of ``EnvConfig``, by attribute name."""


@dataclass(frozen=True)
class EnvConfig:
    """Every setting of ``SurfaceFinishEnv``, by group (module docstring)."""

    setup: SetupConfig = field(default_factory=SetupConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    contact: ContactParameters = field(default_factory=ContactParameters)
    tool: ToolSpec = field(default_factory=ToolSpec)

    def __post_init__(self) -> None:
        for name, cls in GROUPS.items():
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"EnvConfig.{name} must be a {cls.__name__}, "
                                f"got {type(getattr(self, name)).__name__}")
        if self.setup.force_target_N >= self.termination.max_force_N:
            raise ValueError(f"force_target_N {self.setup.force_target_N} N must be below "
                             f"max_force_N {self.termination.max_force_N} N (the episode would "
                             "end at the target)")

    def with_overrides(self, **overrides: Any) -> EnvConfig:
        """A copy with flat field overrides (``force_noise_std_N=0.2``) and/or whole groups
        (``sensing=SensingConfig(...)`` or a dict of that group's fields); ``ValueError``
        naming the valid keys for an unknown one."""
        groups = {name: getattr(self, name) for name in GROUPS}
        flat: dict[str, dict[str, Any]] = {name: {} for name in GROUPS}
        owner = field_owners()
        for key, value in overrides.items():
            if key in GROUPS:
                groups[key] = _group(key, value)
            elif key in owner:
                flat[owner[key]][key] = value
            else:
                raise ValueError(f"unknown env option {key!r}; valid options: groups "
                                 f"{sorted(GROUPS)} or fields {sorted(owner)}")
        return EnvConfig(**{name: replace(groups[name], **flat[name]) if flat[name]
                            else groups[name] for name in GROUPS})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain, JSON-able values by group (``from_dict`` reads them back); ``ValueError``
        if a field holds an object with no plain form (a ``Workpiece``, a ``FinishingTask``)."""
        out = {}
        for name in GROUPS:
            values = {}
            for f in fields(getattr(self, name)):
                values[f.name] = _plain(getattr(getattr(self, name), f.name), f.name)
            out[name] = values
        return out

    @classmethod
    def from_dict(cls, groups: dict[str, dict[str, Any]]) -> EnvConfig:
        """The inverse of ``to_dict`` (missing groups and fields take their defaults)."""
        unknown = set(groups) - set(GROUPS)
        if unknown:
            raise ValueError(f"unknown config groups {sorted(unknown)}; valid: {sorted(GROUPS)}")
        return cls(**{name: _group(name, values) for name, values in groups.items()})


def _group(name: str, value: Any) -> Any:
    cls = GROUPS[name]
    if isinstance(value, cls):
        return value
    if isinstance(value, dict):
        valid = {f.name for f in fields(cls)}
        bad = set(value) - valid
        if bad:
            raise ValueError(f"unknown {name} options {sorted(bad)}; valid: {sorted(valid)}")
        return cls(**{k: _tupled(v) for k, v in value.items()})
    raise TypeError(f"{name} must be a {cls.__name__} or a dict of its fields, "
                    f"got {type(value).__name__}")


def _tupled(value: Any) -> Any:
    """JSON lists back to the tuples the dataclasses hold."""
    return tuple(value) if isinstance(value, list) else value


def _plain(value: Any, name: str) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (tuple, list, np.ndarray)):
        return [float(v) for v in np.asarray(value, dtype=float).ravel()]
    raise ValueError(f"{name} = {type(value).__name__} has no plain form to save; give a "
                     "file or built-in name instead")


def field_owners() -> dict[str, str]:
    """Group name of every field name."""
    owner: dict[str, str] = {}
    for name, cls in GROUPS.items():
        for f in fields(cls):
            if f.name in owner:  # pragma: no cover - a programming error, caught by the tests
                raise RuntimeError(f"field {f.name} is in both {owner[f.name]} and {name}")
            owner[f.name] = name
    return owner


def defaults_table() -> str:
    """A Markdown table of every field: group, name, default, description."""
    rows = ["| Group | Parameter | Default | Description |", "|---|---|---|---|"]
    for name, cls in GROUPS.items():
        for f in fields(cls):
            default = f.default if f.default is not MISSING else "(required)"
            doc = f.metadata.get("doc", "")
            rows.append(f"| {name} | `{f.name}` | `{default!r}` | {doc} |")
    return "\n".join(rows)

