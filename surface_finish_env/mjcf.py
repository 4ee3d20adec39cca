"""Build the MuJoCo model of the task: the robot URDF, the tool, the F/T sensor and the blade.

The robot comes from the same ``example-robot-data`` URDF as the planner's Pinocchio model
(``planners.robot``), and the tool's inertias from the same ``ToolSpec``, so the simulated and
the planned dynamics agree. Bodies and sites named here are part of the env's contract.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from planners.parts import Workpiece
from planners.robot import (
    ARM_JOINT_NAMES,
    DEFAULT_CONTACT_SPOT_RADIUS_M,
    RobotModel,
    ur_description_dir,
)
from surface_finish_env.force_sensing import GRAVITY_MPS2

SERVO_BANDWIDTH_RAD_S = 150.0
"""Bandwidth of each joint's position servo (critically damped): ~7 ms to track a velocity."""

TOOL_BODY, PAD_BODY, PAD_JOINT, PAD_GEOM = "tool", "pad", "pad_slide", "pad"
SENSOR_SITE, TCP_SITE, PAD_TIP_SITE = "ft_sensor", "tcp", "pad_tip"
FORCE_SENSOR, TORQUE_SENSOR = "ft_force", "ft_torque"
WORKPIECE_BODY, WORKPIECE_GEOM = "workpiece", "blade"
TOOL_CAMERA = "tool_camera"


@dataclass(frozen=True)
class ContactParameters:
    """Pad-blade contact. The pad's compliance is its own spring (``ToolSpec``); the contact
    itself is kept stiff (time constant = 2 physics steps) so the pad sets the force-deflection
    law. Friction is not MuJoCo's: a spinning pad slides everywhere in its contact spot, so the
    net tangential force is viscous, F = -mu N v / (omega a) (derived in ``tool_friction``)."""

    friction_coefficient: float = field(default=0.3, metadata={
        "doc": "Coulomb friction μ of the pad on the part [-]"})
    spindle_speed_rad_s: float = field(default=2.0 * np.pi * 1500.0 / 60.0, metadata={
        "doc": "spindle speed ω (1500 rpm) [rad/s]"})
    contact_spot_radius_m: float = field(default=DEFAULT_CONTACT_SPOT_RADIUS_M, metadata={
        "doc": "radius a of the pad's contact spot [m]"})
    solref_timeconst_s: float | None = field(default=None, metadata={
        "doc": "MuJoCo contact time constant [s]; None: two physics steps"})
    solref_dampratio: float = field(default=1.0, metadata={
        "doc": "MuJoCo contact damping ratio [-]"})
    solimp: tuple[float, float, float, float, float] = field(
        default=(0.95, 0.99, 0.001, 0.5, 2.0), metadata={"doc": "MuJoCo contact impedance"})

    def __post_init__(self) -> None:
        if not self.friction_coefficient >= 0.0:
            raise ValueError(f"friction_coefficient must be >= 0, got {self.friction_coefficient}")
        if not self.spindle_speed_rad_s >= 0.0:
            raise ValueError(f"spindle_speed_rad_s must be >= 0, got {self.spindle_speed_rad_s}")
        if not self.contact_spot_radius_m > 0.0:
            raise ValueError(f"contact_spot_radius_m must be > 0, got {self.contact_spot_radius_m}")
        if self.solref_timeconst_s is not None and not self.solref_timeconst_s > 0.0:
            raise ValueError(f"solref_timeconst_s must be > 0, got {self.solref_timeconst_s}")


@dataclass(frozen=True)
class ServoGains:
    """Joint servo gains: stiffness kp [N m/rad] and damping kv [N m s/rad] per joint."""

    kp: np.ndarray
    kv: np.ndarray


def servo_gains(
    robot: RobotModel, q: np.ndarray, bandwidth_rad_s: float = SERVO_BANDWIDTH_RAD_S,
    damping_ratio: float = 1.0,
) -> ServoGains:
    """Gains that give each joint, alone, the stated bandwidth and damping at configuration
    ``q``: kp = M_ii w^2, kv = 2 zeta M_ii w, with M_ii the joint-space inertia (tool included)."""
    M = pin.crba(robot.model, robot.new_data(), np.asarray(q, dtype=float))
    inertia = np.diag(M).copy()
    return ServoGains(inertia * bandwidth_rad_s**2, 2.0 * damping_ratio * inertia * bandwidth_rad_s)


def _urdf_for_mujoco(robot: RobotModel) -> str:
    """The URDF text with absolute mesh paths and MuJoCo's compiler options (no visuals: the
    .dae files are not readable by MuJoCo; the collision STLs are used for display)."""
    text = robot.urdf_path.read_text()
    text = text.replace("package://example-robot-data/robots/ur_description",
                        str(ur_description_dir()))
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    options = ('<mujoco><compiler discardvisual="false" fusestatic="false" strippath="false" '
               'balanceinertia="false" autolimits="true"/></mujoco>')
    return text.replace("</robot>", options + "</robot>")


def _set_inertia(body: mujoco.MjsBody, inertia) -> None:
    """Explicit inertial of ``body`` from a Pinocchio inertia expressed in the body frame."""
    body.mass = float(inertia.mass)
    body.ipos = np.asarray(inertia.lever, dtype=float)
    I = np.asarray(inertia.inertia, dtype=float)
    body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    body.explicitinertial = True


def build_model(
    robot: RobotModel,
    workpiece: Workpiece,
    timestep_s: float = 0.002,
    contact: ContactParameters | None = None,
    servo: ServoGains | None = None,
    heightfield_shape: tuple[int, int] | None = None,
) -> mujoco.MjModel:
    """Compile the task model. The workpiece is a mocap body (its pose is in
    ``data.mocap_pos/quat``).

    Joints take velocity commands like a UR controller's ``speedj``: the commanded velocity
    (ctrl [rad/s], within the URDF velocity limits) is integrated into a position target
    (the actuator's activation) that a PD servo tracks, with torque limited to the URDF effort
    and gravity compensation routed through the actuators. A pure velocity (damping) servo
    would need a steady velocity error to press on the part and let the tool creep along the
    slope; the integrated target holds position as a real joint controller does. ``servo``
    defaults to ``servo_gains`` at the zero configuration.
    """
    contact = ContactParameters() if contact is None else contact
    servo = servo_gains(robot, np.zeros(robot.nq)) if servo is None else servo
    tool = robot.tool
    spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(robot))
    spec.modelname = f"surface_finish_{robot.name}"
    spec.option.timestep = timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.gravity = [0.0, 0.0, -GRAVITY_MPS2]
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480

    # Only the pad touches anything: arm meshes are for display.
    for geom in spec.geoms:
        geom.contype, geom.conaffinity, geom.group = 0, 0, 1
        geom.rgba = [0.7, 0.72, 0.75, 1.0]

    for i, name in enumerate(ARM_JOINT_NAMES):
        joint = spec.joint(name)
        joint.actgravcomp = True
        actuator = spec.add_actuator(name=name, target=name,
                                     trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_intvelocity(kp=float(servo.kp[i]), kv=float(servo.kv[i]))
        actuator.actrange = [float(robot.position_lower[i]), float(robot.position_upper[i])]
        actuator.actlimited = True
        vmax = float(robot.velocity_limits[i])
        actuator.ctrlrange = [-vmax, vmax]
        actuator.ctrllimited = True
        effort = float(robot.effort_limits[i])
        actuator.forcerange = [-effort, effort]
        actuator.forcelimited = True
    for body in spec.bodies:
        if body.name not in ("world",):
            body.gravcomp = 1.0

    # Tool on the flange: sensor site at the flange, rigid spindle, pad on a compliant slide.
    flange = spec.body("tool0")
    tool_body = flange.add_body(name=TOOL_BODY)
    _set_inertia(tool_body, tool.spindle_inertia_tool0())
    tool_body.gravcomp = 1.0
    tool_body.add_site(name=SENSOR_SITE, size=[0.01, 0.0, 0.0], rgba=[0.9, 0.5, 0.1, 1.0])
    tool_body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[tool.spindle_radius_m, 0.5 * tool.spindle_length_m, 0.0],
                       pos=[0.0, 0.0, 0.5 * tool.spindle_length_m], contype=0, conaffinity=0,
                       group=1, mass=0.0, rgba=[0.2, 0.25, 0.3, 0.35])  # see the pad
    tool_body.add_camera(name=TOOL_CAMERA, **_look_at(
        eye=np.array([-0.1, 0.14, 0.1]), target=np.array([0.0, 0.0, tool.spindle_length_m]),
        up=np.array([0.0, 0.0, -1.0])), fovy=45.0)
    pad_body = tool_body.add_body(name=PAD_BODY)
    _set_inertia(pad_body, tool.pad_inertia_tool0())
    pad_body.gravcomp = 0.0  # the pad hangs on its spring, not on the arm's motors
    pad_body.add_joint(name=PAD_JOINT, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                       stiffness=tool.pad_stiffness_N_per_m,
                       damping=tool.pad_damping_N_s_per_m,
                       range=[-tool.pad_travel_m, 0.002], limited=True)
    timeconst = (2.0 * timestep_s if contact.solref_timeconst_s is None
                 else contact.solref_timeconst_s)
    pad_body.add_geom(name=PAD_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[tool.pad_radius_m, 0.0, 0.0],
                      pos=[0.0, 0.0, tool.pad_centre_offset_m], mass=0.0,
                      condim=1, contype=1, conaffinity=1, priority=1,
                      solref=[timeconst, contact.solref_dampratio], solimp=list(contact.solimp),
                      rgba=[0.95, 0.85, 0.3, 1.0])
    # The rigid TCP (the planner's frame) and the pad tip, which follows the pad's compression.
    tool_body.add_site(name=TCP_SITE, pos=tool.tcp_offset_m, size=[0.002, 0.0, 0.0],
                       rgba=[0.0, 1.0, 0.0, 1.0], group=4)
    pad_body.add_site(name=PAD_TIP_SITE, pos=tool.tcp_offset_m, size=[0.003, 0.0, 0.0],
                      rgba=[1.0, 0.0, 0.0, 1.0])
    spec.add_sensor(name=FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=SENSOR_SITE)
    spec.add_sensor(name=TORQUE_SENSOR, type=mujoco.mjtSensor.mjSENS_TORQUE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=SENSOR_SITE)

    # The blade: a heightfield sampled from the analytic surface, on a mocap body.
    nrow, ncol = (heightfield_resolution(workpiece) if heightfield_shape is None
                  else heightfield_shape)
    data, size, z_offset = workpiece.heightfield(nrow, ncol)
    spec.add_hfield(name="blade", nrow=nrow, ncol=ncol, size=size.tolist(),
                    userdata=data.ravel().astype(np.float32).tolist())
    wp_body = spec.worldbody.add_body(name=WORKPIECE_BODY, mocap=True,
                                      pos=workpiece.p_world_workpiece.tolist(),
                                      quat=_quat_from_matrix(workpiece.R_world_workpiece).tolist())
    cx, cy = workpiece.heightfield_centre_m
    wp_body.add_geom(name=WORKPIECE_GEOM, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="blade",
                     pos=[float(cx), float(cy), z_offset], condim=1, contype=1, conaffinity=1,
                     rgba=[0.55, 0.6, 0.7, 1.0])

    # Display only: a floor and lights.
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05],
                            pos=[0.0, 0.0, -0.2], contype=0, conaffinity=0, group=1,
                            rgba=[0.3, 0.32, 0.35, 1.0])
    spec.worldbody.add_light(pos=[0.5, 0.0, 2.0], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_camera(name="overview", pos=[2.0, -1.4, 1.3],
                              xyaxes=[0.6, 0.8, 0.0, -0.35, 0.26, 0.9])
    return spec.compile()


HEIGHTFIELD_CHORD_ERROR_M = 3e-5
"""Largest sag of a heightfield cell's plane below the curved surface it samples [m]."""


def heightfield_resolution(workpiece: Workpiece, minimum: int = 128,
                           maximum: int = 1024) -> tuple[int, int]:
    """(nrow, ncol) of the heightfield: cells small enough that a plane through a cell's
    corners sags at most ``HEIGHTFIELD_CHORD_ERROR_M`` below the surface (κ d² / 8 for a cell
    of size d on a curvature κ, κ the largest principal curvature over the footprint), and
    at least ``minimum`` samples per side (128²: the blade's cells are 1.9 x 4.7 mm)."""
    x0, x1, y0, y1 = workpiece.surface.bounds_m
    x, y = np.meshgrid(np.linspace(x0, x1, 64), np.linspace(y0, y1, 64))
    k1, k2 = workpiece.surface.principal_curvatures(x, y)
    inside = workpiece.surface.inside(x, y)
    kappa = float(np.max(np.maximum(np.abs(k1), np.abs(k2))[inside], initial=0.0))
    cell = np.sqrt(8.0 * HEIGHTFIELD_CHORD_ERROR_M / max(kappa, 1e-9))

    def count(length: float) -> int:
        return int(np.clip(np.ceil(length / cell) + 1, minimum, maximum))

    return count(y1 - y0), count(x1 - x0)


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> dict:
    """Camera ``pos`` and ``xyaxes`` (in the parent body frame) looking from eye at target."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    x_cam = np.cross(forward, up)
    x_cam /= np.linalg.norm(x_cam)
    y_cam = np.cross(-forward, x_cam)
    return {"pos": eye.tolist(), "xyaxes": [*x_cam.tolist(), *y_cam.tolist()]}


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(R, dtype=float).ravel())
    return quat
