"""The robot: a UR arm from ``example-robot-data`` plus the polishing tool, in Pinocchio.

The same URDF file is loaded here and by the simulator (``surface_finish_env.mjcf``), so the
planner and the simulation share kinematics and inertias. Frames:

- ``world``: the robot base (URDF ``world`` link, z up), metres.
- ``tool0``: the flange frame of the URDF (z out of the flange).
- ``tcp``: the tool centre point, ``tool.tcp_offset_m`` from ``tool0`` along its z axis, same
  orientation. The tool convention of the task: z into the surface along its normal, y along the
  direction of travel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np
import pinocchio as pin

ROBOT_URDFS = {"ur10": "ur10_robot.urdf", "ur5": "ur5_robot.urdf"}
"""Valid robot names and their URDF file in ``example-robot-data``."""

ARM_JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

# Joint acceleration limits [rad/s^2]: not in the URDF. UR arms allow far more (the controller
# caps joint acceleration at 40 rad/s^2 and defaults to 1.4 rad/s^2 for movej); these are a
# polishing-friendly middle: large joints 5 rad/s^2, wrist joints 10 rad/s^2.
DEFAULT_ACCELERATION_LIMITS = (5.0, 5.0, 5.0, 10.0, 10.0, 10.0)


def ur_description_dir() -> Path:
    """The ``ur_description`` folder that ``example-robot-data`` installs (URDFs and meshes)."""
    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError as exc:  # pragma: no cover - install problem
        raise ImportError("example-robot-data is not installed: pip install example-robot-data"
                          ) from exc
    path = Path(
        str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description"))
    )
    if not path.is_dir():  # pragma: no cover - install problem
        raise ImportError(f"example-robot-data has no ur_description folder at {path}")
    return path


def urdf_path(robot: str) -> Path:
    """Path of the URDF of ``robot`` (one of ``ROBOT_URDFS``)."""
    if robot not in ROBOT_URDFS:
        raise ValueError(f"unknown robot {robot!r}; valid robots: {sorted(ROBOT_URDFS)}")
    return ur_description_dir() / "urdf" / ROBOT_URDFS[robot]


DEFAULT_CONTACT_SPOT_RADIUS_M = 0.01
"""Radius a of the pad's contact spot [m] (the 15 mm spherical pad pressed 2.5 mm at 10 N:
√(2Rδ) ≈ 8.7 mm, rounded up): the raster's default step-over and the env's
``ContactParameters.contact_spot_radius_m`` both read it."""


@dataclass(frozen=True)
class ToolSpec:
    """The polishing tool on the flange: F/T sensor, spindle, and a compliant spherical pad.

    Geometry along ``tool0`` z: the sensor (a disc at the flange), the spindle (a cylinder of
    ``spindle_length_m``), and the pad (a sphere of ``pad_radius_m`` centred at the spindle end).
    The pad rides on a short slide along the tool axis with ``pad_stiffness_N_per_m``: the
    physical compliance of a polishing bonnet or foam pad, independent of MuJoCo's contact
    softness. The TCP is the undeflected pad tip.
    """

    spindle_length_m: float = field(default=0.15, metadata={
        "doc": "flange to pad centre along the tool axis [m]"})
    spindle_radius_m: float = field(default=0.035, metadata={"doc": "spindle radius [m]"})
    tool_mass_kg: float = field(default=1.0, metadata={
        "doc": "sensor + spindle + motor, rigid on the flange [kg]"})
    pad_radius_m: float = field(default=0.015, metadata={"doc": "radius of the spherical pad [m]"})
    pad_mass_kg: float = field(default=0.05, metadata={"doc": "mass of the pad on its slide [kg]"})
    pad_stiffness_N_per_m: float = field(default=4000.0, metadata={
        "doc": "stiffness of the pad's compliant slide [N/m]"})
    pad_damping_ratio: float = field(default=0.7, metadata={
        "doc": "damping ratio of the pad on its slide [-]"})
    pad_travel_m: float = field(default=0.012, metadata={
        "doc": "slide range of the pad (compression) [m]"})

    def __post_init__(self) -> None:
        for name in ("spindle_length_m", "spindle_radius_m", "tool_mass_kg", "pad_radius_m",
                     "pad_mass_kg", "pad_stiffness_N_per_m", "pad_damping_ratio", "pad_travel_m"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"ToolSpec.{name} must be a positive finite number, got {value}")

    @property
    def pad_centre_offset_m(self) -> float:
        """Distance from ``tool0`` to the pad sphere centre along the tool axis [m]."""
        return self.spindle_length_m

    @property
    def tcp_offset_m(self) -> np.ndarray:
        """Tool centre point (undeflected pad tip) in the ``tool0`` frame, xyz [m]."""
        return np.array([0.0, 0.0, self.spindle_length_m + self.pad_radius_m])

    @property
    def tool_com_offset_m(self) -> float:
        """Centre of mass of the rigid tool part along the tool axis from ``tool0`` [m]."""
        return 0.5 * self.spindle_length_m

    @property
    def pad_damping_N_s_per_m(self) -> float:
        """Viscous damping of the pad slide [N s/m] for the stated damping ratio."""
        return 2.0 * self.pad_damping_ratio * np.sqrt(self.pad_stiffness_N_per_m * self.pad_mass_kg)

    @property
    def total_mass_kg(self) -> float:
        return self.tool_mass_kg + self.pad_mass_kg

    def spindle_inertia_tool0(self) -> pin.Inertia:
        """Inertia of the rigid tool part (a solid cylinder on the axis) about ``tool0``."""
        spindle = pin.Inertia.FromCylinder(
            self.tool_mass_kg, self.spindle_radius_m, self.spindle_length_m
        )
        return pin.SE3(np.eye(3), np.array([0, 0, self.tool_com_offset_m])).act(spindle)

    def pad_inertia_tool0(self) -> pin.Inertia:
        """Inertia of the pad (a solid sphere) at rest, about ``tool0``."""
        pad = pin.Inertia.FromSphere(self.pad_mass_kg, self.pad_radius_m)
        return pin.SE3(np.eye(3), np.array([0, 0, self.pad_centre_offset_m])).act(pad)

    def rigid_inertia_tool0(self) -> pin.Inertia:
        """Inertia of the whole tool, pad at rest, about ``tool0``: the planner's tool model."""
        return self.spindle_inertia_tool0() + self.pad_inertia_tool0()


@dataclass(frozen=True)
class RobotModel:
    """A UR arm with the tool attached, as a Pinocchio model, plus its limits (SI units).

    ``model`` carries the tool's inertia on the last joint and the frames ``tool0`` and ``tcp``.
    """

    name: str
    urdf_path: Path
    tool: ToolSpec
    model: pin.Model
    tcp_frame_id: int
    flange_frame_id: int
    position_lower: np.ndarray  # [rad]
    position_upper: np.ndarray  # [rad]
    velocity_limits: np.ndarray  # [rad/s]
    effort_limits: np.ndarray  # [N m]
    acceleration_limits: np.ndarray  # [rad/s^2]
    _data: pin.Data = field(repr=False, compare=False, default=None)  # type: ignore[assignment]

    @property
    def nq(self) -> int:
        return self.model.nq

    def new_data(self) -> pin.Data:
        return self.model.createData()

    def tcp_pose(self, q: np.ndarray, data: pin.Data | None = None) -> pin.SE3:
        """World pose of the TCP frame at joint positions ``q`` [rad]."""
        data = self._data if data is None else data
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return pin.SE3(data.oMf[self.tcp_frame_id])

    def tcp_jacobian_world(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """6x6 TCP Jacobian, rows [v; w] in the world frame at the TCP (LOCAL_WORLD_ALIGNED)."""
        data = self._data if data is None else data
        return pin.computeFrameJacobian(
            self.model, data, np.asarray(q, dtype=float), self.tcp_frame_id,
            pin.LOCAL_WORLD_ALIGNED,
        )

    def check_configuration(self, q: np.ndarray, what: str = "configuration") -> np.ndarray:
        """Return ``q`` as a float array; raise ``ValueError`` on wrong shape, NaN or limits."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"{what} must have shape ({self.nq},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"{what} contains non-finite values: {q}")
        bad = np.flatnonzero((q < self.position_lower) | (q > self.position_upper))
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"{what}: joint {ARM_JOINT_NAMES[j]} = {q[j]:.4f} rad is outside "
                f"[{self.position_lower[j]:.4f}, {self.position_upper[j]:.4f}]"
            )
        return q


def load_robot(
    name: str = "ur10",
    tool: ToolSpec | None = None,
    acceleration_limits: np.ndarray | None = None,
) -> RobotModel:
    """Load ``name`` (``"ur10"`` or ``"ur5"``) from example-robot-data and attach ``tool``.

    Args:
        name: robot name, one of ``ROBOT_URDFS``.
        tool: the tool on the flange; ``ToolSpec()`` by default.
        acceleration_limits: joint acceleration limits [rad/s^2], shape (6,);
            ``DEFAULT_ACCELERATION_LIMITS`` by default.
    """
    tool = ToolSpec() if tool is None else tool
    path = urdf_path(name)
    model = pin.buildModelFromUrdf(str(path))
    flange_id = model.getFrameId("tool0")
    if flange_id >= model.nframes:  # pragma: no cover - URDF changed
        raise ValueError(f"{path} has no tool0 frame")
    flange = model.frames[flange_id]
    joint_id = flange.parentJoint
    # The tool is rigid on the flange: add its inertia to the last joint's body.
    model.appendBodyToJoint(joint_id, tool.rigid_inertia_tool0(), flange.placement)
    tcp_placement = flange.placement * pin.SE3(np.eye(3), tool.tcp_offset_m)
    tcp_id = model.addFrame(
        pin.Frame("tcp", joint_id, flange.parentFrame, tcp_placement, pin.FrameType.OP_FRAME)
    )
    names = tuple(model.names[1:])
    if names != ARM_JOINT_NAMES:  # pragma: no cover - URDF changed
        raise ValueError(f"{path}: unexpected joints {names}")
    acc = np.array(DEFAULT_ACCELERATION_LIMITS if acceleration_limits is None
                   else acceleration_limits, dtype=float)
    if acc.shape != (6,) or not np.all(np.isfinite(acc)) or np.any(acc <= 0):
        raise ValueError(f"acceleration_limits must be 6 positive finite values, got {acc}")
    return RobotModel(
        name=name,
        urdf_path=path,
        tool=tool,
        model=model,
        tcp_frame_id=tcp_id,
        flange_frame_id=flange_id,
        position_lower=model.lowerPositionLimit.copy(),
        position_upper=model.upperPositionLimit.copy(),
        velocity_limits=model.velocityLimit.copy(),
        effort_limits=model.effortLimit.copy(),
        acceleration_limits=acc,
        _data=model.createData(),
    )
