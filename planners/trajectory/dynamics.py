"""Rigid-body dynamics and TCP kinematics of a Pinocchio model as CasADi SX functions (eq. 1).

PyPI Pinocchio ships without ``pinocchio.casadi``, so the recursive Newton-Euler algorithm and the
forward kinematics are restated here in CasADi, reading every parameter from the Pinocchio model
(``jointPlacements``, joint axes, ``inertias``, the frame placement, ``gravity``). Conventions are
Pinocchio's: body velocities (linear first) in the joint frames, spatial accelerations, inertias
about the joint origin with the centre of mass ``lever`` and the rotational inertia at the CoM.

Only 1-DoF revolute joints are supported (``JointModelRX/RY/RZ`` and ``RevoluteUnaligned``), which
covers serial arms such as the UR family.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
         "JointModelRZ": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class CasadiDynamics:
    """CasADi functions of one robot (all SX, so they can be ``map``-ed and differentiated).

    - ``rnea(q, qd, qdd) -> tau``: inverse dynamics [N m] (eq. 1, u = RNEA(q, q̇, q̈)).
    - ``aba(q, qd, tau) -> qdd``: forward dynamics [rad/s^2], q̈ = H⁻¹(u − C q̇ − g).
    - ``tcp(q, qd) -> (p_world, R_world_tcp, v_world)``: TCP position [m], orientation and
      linear velocity J_v q̇ [m/s] in the world frame.
    - ``tcp_jacobian(q) -> J_v``: translational Jacobian (3, nv) of the TCP point, world frame.
    - ``tcp_acceleration(q, qd, qdd) -> a_world``: classical linear acceleration of the TCP
      point, d(J_v q̇)/dt = J_v q̈ + J̇_v q̇ [m/s^2], world frame.
    """

    nq: int
    rnea: ca.Function
    aba: ca.Function
    tcp: ca.Function
    tcp_jacobian: ca.Function
    tcp_acceleration: ca.Function


def joint_axes(model: pin.Model) -> np.ndarray:
    """Unit rotation axis of every joint in its own frame, (njoints - 1, 3).

    Raises ``ValueError`` for joints other than 1-DoF revolute ones.
    """
    axes = []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        name = joint.shortname()
        if name in _AXES:
            axes.append(_AXES[name])
        elif name == "JointModelRevoluteUnaligned":
            axes.append(np.asarray(joint.extract().axis, dtype=float).ravel())
        else:
            raise ValueError(
                f"joint {model.names[i]!r} is {name}; only revolute joints "
                f"({sorted(_AXES)} or JointModelRevoluteUnaligned) are supported"
            )
    axes = np.asarray(axes, dtype=float)
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def _rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues' rotation about a constant unit ``axis``; SX drops the zero terms."""
    k = ca.DM(pin.skew(axis))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1.0 - ca.cos(angle)) * (k @ k)


def build_dynamics(model: pin.Model, tcp_frame_id: int) -> CasadiDynamics:
    """CasADi RNEA, forward dynamics and TCP kinematics of ``model`` (frame ``tcp_frame_id``)."""
    nv = model.nv
    if model.nq != nv or model.njoints - 1 != nv:
        raise ValueError("only chains of 1-DoF joints with nq == nv are supported")
    axes = joint_axes(model)
    q, qd, qdd = ca.SX.sym("q", nv), ca.SX.sym("qd", nv), ca.SX.sym("qdd", nv)

    # Forward pass: placements, body velocities and spatial accelerations (joint frames).
    parents = list(model.parents)
    rot_parent, pos_parent = [None] * model.njoints, [None] * model.njoints
    rot_world, pos_world = [None] * model.njoints, [None] * model.njoints
    lin_v, ang_v = [None] * model.njoints, [None] * model.njoints
    lin_a, ang_a = [None] * model.njoints, [None] * model.njoints
    lin_k, ang_k = [None] * model.njoints, [None] * model.njoints  # as lin_a, ang_a, no gravity
    rot_world[0], pos_world[0] = ca.SX.eye(3), ca.SX.zeros(3)
    lin_v[0], ang_v[0] = ca.SX.zeros(3), ca.SX.zeros(3)
    lin_a[0] = ca.SX(-np.asarray(model.gravity.linear))  # a_0 = -g
    ang_a[0] = ca.SX(-np.asarray(model.gravity.angular))
    lin_k[0], ang_k[0] = ca.SX.zeros(3), ca.SX.zeros(3)
    for i in range(1, model.njoints):
        j, p = i - 1, parents[i]
        axis = axes[j]
        placement = model.jointPlacements[i]
        rot = ca.DM(placement.rotation) @ _rotation(axis, q[j])  # parent_R_i(q)
        pos = ca.DM(placement.translation)  # parent_p_i
        rot_parent[i], pos_parent[i] = rot, pos
        rot_world[i] = rot_world[p] @ rot
        pos_world[i] = pos_world[p] + rot_world[p] @ pos
        s_qd = ca.DM(axis) * qd[j]  # S q̇ (angular only)
        ang_v[i] = rot.T @ ang_v[p] + s_qd
        lin_v[i] = rot.T @ (lin_v[p] + ca.cross(ang_v[p], pos))
        ang_a[i] = rot.T @ ang_a[p] + ca.DM(axis) * qdd[j] + ca.cross(ang_v[i], s_qd)
        lin_a[i] = rot.T @ (lin_a[p] + ca.cross(ang_a[p], pos)) + ca.cross(lin_v[i], s_qd)
        ang_k[i] = rot.T @ ang_k[p] + ca.DM(axis) * qdd[j] + ca.cross(ang_v[i], s_qd)
        lin_k[i] = rot.T @ (lin_k[p] + ca.cross(ang_k[p], pos)) + ca.cross(lin_v[i], s_qd)

    # Body forces f_i = I a_i + v_i x* I v_i, then the backward pass (eq. 1).
    f_lin, f_ang = [None] * model.njoints, [None] * model.njoints
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        m, c = float(inertia.mass), ca.DM(inertia.lever)
        i_com = ca.DM(inertia.inertia)
        h_lin = m * (lin_v[i] + ca.cross(ang_v[i], c))
        h_ang = i_com @ ang_v[i] + ca.cross(c, h_lin)
        a_lin = m * (lin_a[i] + ca.cross(ang_a[i], c))
        a_ang = i_com @ ang_a[i] + ca.cross(c, a_lin)
        f_lin[i] = a_lin + ca.cross(ang_v[i], h_lin)
        f_ang[i] = a_ang + ca.cross(ang_v[i], h_ang) + ca.cross(lin_v[i], h_lin)
    tau = [None] * nv
    for i in range(model.njoints - 1, 0, -1):
        tau[i - 1] = ca.dot(ca.DM(axes[i - 1]), f_ang[i])
        p = parents[i]
        if p > 0:
            rf = rot_parent[i] @ f_lin[i]
            f_lin[p] = f_lin[p] + rf
            f_ang[p] = f_ang[p] + rot_parent[i] @ f_ang[i] + ca.cross(pos_parent[i], rf)
    tau = ca.vertcat(*tau)
    rnea = ca.Function("rnea", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"])

    # Forward dynamics: H = dτ/dq̈ (τ is linear in q̈), b = τ(q, q̇, 0).
    u = ca.SX.sym("tau", nv)
    mass_matrix = ca.jacobian(tau, qdd)
    bias = ca.substitute(tau, qdd, ca.SX.zeros(nv))
    aba = ca.Function("aba", [q, qd, u], [ca.solve(mass_matrix, u - bias)],
                      ["q", "qd", "tau"], ["qdd"])

    # TCP frame: world position, orientation and linear velocity (J_v q̇).
    frame = model.frames[tcp_frame_id]
    jf = frame.parentJoint
    p_f, r_f = ca.DM(frame.placement.translation), ca.DM(frame.placement.rotation)
    p_world = pos_world[jf] + rot_world[jf] @ p_f
    r_world = rot_world[jf] @ r_f
    v_world = rot_world[jf] @ (lin_v[jf] + ca.cross(ang_v[jf], p_f))
    tcp = ca.Function("tcp", [q, qd], [p_world, r_world, v_world],
                      ["q", "qd"], ["p_world", "R_world_tcp", "v_world"])
    tcp_jacobian = ca.Function("tcp_jacobian", [q], [ca.jacobian(p_world, q)], ["q"], ["J_v"])
    # Classical acceleration of the TCP point: the spatial acceleration (without gravity)
    # moved to the point, plus ω × v of the point.
    v_point = lin_v[jf] + ca.cross(ang_v[jf], p_f)
    a_point = lin_k[jf] + ca.cross(ang_k[jf], p_f) + ca.cross(ang_v[jf], v_point)
    tcp_acceleration = ca.Function("tcp_acceleration", [q, qd, qdd], [rot_world[jf] @ a_point],
                                   ["q", "qd", "qdd"], ["a_world"])
    return CasadiDynamics(nv, rnea, aba, tcp, tcp_jacobian, tcp_acceleration)
