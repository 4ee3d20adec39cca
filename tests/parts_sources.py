"""Part sources made from closed-form surfaces, and the checks the part tests share.

Meshes, scans and height grids are generated from a ``HeightSurface`` whose truth is known, so
a loaded part can be compared with it: heights, normals, and MuJoCo's contact depth.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from planners.inverse_kinematics import solve_tcp_ik
from planners.parts import HeightSurface, Workpiece
from planners.parts.mesh_export import grid_mesh  # noqa: F401  (the tests' mesh source)
from planners.programs import DEFAULT_SEED_Q, FinishingPath

TRAVEL_WORLD = np.array([[0.0, -1.0, 0.0]])  # the tool's y axis, made normal to z


def press_pad(robot, model: mujoco.MjModel, data: mujoco.MjData, foot_world: np.ndarray,
              normal_world: np.ndarray, depth_m: float, q_seed: np.ndarray) -> np.ndarray:
    """Put the arm (IK from ``q_seed``) where the undeflected pad tip sits ``depth_m`` [m] below
    the surface point ``foot_world`` along its outward normal, tool axis on the normal, and run
    ``mj_forward``; returns the joint positions [rad]."""
    R = FinishingPath.along(foot_world[None], normal_world[None], TRAVEL_WORLD).R_world_tool[0]
    q = solve_tcp_ik(robot, pin.SE3(R, foot_world - depth_m * normal_world), q_seed).q
    data.qpos[:] = 0.0
    data.qpos[:6] = q
    mujoco.mj_forward(model, data)
    return q


def assert_derivatives_match_finite_differences(surface: HeightSurface, points, scalar_atol: float,
                                                step_m: float = 1e-6) -> None:
    """Central differences of step ``step_m``: truncation ~h² h\'\'\' and rounding ~1e-16/h, so
    1e-8 on slopes and 1e-6 1/m on curvatures; ``derivatives_at`` (the scalar path) equals the
    array path to ``scalar_atol``."""
    h = step_m
    for x, y in points:
        h_x, h_y = surface.gradient(x, y)
        assert h_x == pytest.approx(
            (surface.height(x + h, y) - surface.height(x - h, y)) / (2 * h), abs=1e-8)
        assert h_y == pytest.approx(
            (surface.height(x, y + h) - surface.height(x, y - h)) / (2 * h), abs=1e-8)
        h_xx, h_xy, h_yy = surface.hessian(x, y)

        def grad(a, b):
            return np.array(surface.gradient(a, b))

        np.testing.assert_allclose([h_xx, h_xy], (grad(x + h, y) - grad(x - h, y)) / (2 * h),
                                   atol=1e-6)
        assert h_yy == pytest.approx((grad(x, y + h) - grad(x, y - h))[1] / (2 * h), abs=1e-6)
        np.testing.assert_allclose(surface.derivatives_at(x, y),
                                   [surface.height(x, y), h_x, h_y, h_xx, h_xy, h_yy],
                                   atol=scalar_atol)



def polar_cap_mesh(surface: HeightSurface, radius_m: float, ring_step_m: float,
                   solid: bool) -> trimesh.Trimesh:
    """The surface over the disc of ``radius_m`` as rings ``ring_step_m`` apart (edges of about
    that length); ``solid``: closed by the flat disc at the rim's height (rotationally
    symmetric parts: the rim is level)."""
    rings = max(2, int(np.ceil(radius_m / ring_step_m)))
    segments = max(8, int(np.ceil(2.0 * np.pi * radius_m / ring_step_m)))
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    r = np.linspace(0.0, radius_m, rings + 1)[1:]
    R, T = np.meshgrid(r, theta, indexing="ij")  # (rings, segments)
    X, Y = R * np.cos(T), R * np.sin(T)
    vertices = [[0.0, 0.0, float(surface.height(0.0, 0.0))]]
    vertices += np.column_stack([X.ravel(), Y.ravel(), surface.height(X, Y).ravel()]).tolist()
    vertices = np.asarray(vertices)
    idx = 1 + np.arange(rings * segments).reshape(rings, segments)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.column_stack([np.zeros(segments, int), idx[0], nxt[0]])]
    a, b, c, d = idx[:-1].ravel(), nxt[:-1].ravel(), nxt[1:].ravel(), idx[1:].ravel()
    faces += [np.column_stack([a, d, c]), np.column_stack([a, c, b])]
    if solid:
        centre = len(vertices)
        rim_z = vertices[idx[-1], 2].mean()
        vertices = np.vstack([vertices, [0.0, 0.0, rim_z]])
        faces.append(np.column_stack([np.full(segments, centre), nxt[-1], idx[-1]]))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    if solid:
        mesh.fix_normals()
    return mesh


def noisy_scan(surface: HeightSurface, rng: np.random.Generator, *, density_per_mm2: float = 1.0,
               noise_m: float = 2e-4, stray_fraction: float = 0.03,
               hole: tuple[float, float, float] | None = None) -> np.ndarray:
    """(N, 3) points on ``surface`` at random over its footprint, ``density_per_mm2`` points
    per mm², with Gaussian height noise ``noise_m``, ``stray_fraction`` stray returns 2-30 mm
    off the surface, and no points in ``hole`` (x, y, radius) [m]."""
    x0, x1, y0, y1 = surface.bounds_m
    count = int(density_per_mm2 * (x1 - x0) * (y1 - y0) * 1e6)
    x, y = rng.uniform(x0, x1, count), rng.uniform(y0, y1, count)
    keep = surface.inside(x, y)
    if hole is not None:
        keep &= np.hypot(x - hole[0], y - hole[1]) > hole[2]
    x, y = x[keep], y[keep]
    points = np.column_stack([x, y, surface.height(x, y) + rng.normal(0.0, noise_m, x.size)])
    strays = int(stray_fraction * len(points))
    sx, sy = rng.uniform(x0, x1, strays), rng.uniform(y0, y1, strays)
    offset = rng.choice([-1.0, 1.0], strays) * rng.uniform(0.002, 0.03, strays)
    stray_points = np.column_stack([sx, sy, surface.height(sx, sy) + offset])
    points = np.vstack([points, stray_points])
    return points[rng.permutation(len(points))]


def surface_errors(loaded: HeightSurface, truth: HeightSurface, margin_m: float,
                   count: int = 20000, seed: int = 0) -> dict[str, float]:
    """Max and RMS height error [m], max normal angle [deg] of ``loaded`` against ``truth`` at
    random points of ``truth``'s footprint at least ``margin_m`` inside its edge (the surface
    frames coincide), and the fraction of those points that ``loaded`` counts as inside."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = truth.bounds_m
    x, y = rng.uniform(x0, x1, count), rng.uniform(y0, y1, count)
    keep = truth.edge_distance_m(x, y) >= margin_m
    x, y = x[keep], y[keep]
    error = loaded.height(x, y) - truth.height(x, y)
    cosine = np.clip(np.sum(loaded.normal(x, y) * truth.normal(x, y), axis=-1), -1.0, 1.0)
    return {"max_height_m": float(np.abs(error).max()),
            "rms_height_m": float(np.sqrt(np.mean(error**2))),
            "max_normal_deg": float(np.degrees(np.arccos(cosine)).max()),
            "inside_fraction": float(loaded.inside(x, y).mean())}


def contact_depth_errors(model: mujoco.MjModel, robot, truth: Workpiece, depth_m: float,
                         points: int = 10, margin_m: float = 0.02, seed: int = 0) -> np.ndarray:
    """Press the pad ``depth_m`` into the *true* surface (``truth``) at random points of its
    footprint ``margin_m`` inside the edge, the tool on the true normal (IK from the blade's
    seed, continued), and return MuJoCo's deepest contact distance + ``depth_m`` per point
    [m] (0: the collision shape lies on the truth). The method of
    test_workpiece.py::test_heightfield_contacts_lie_on_the_analytic_surface."""
    from surface_finish_env import mjcf

    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = truth.surface.bounds_m
    q = DEFAULT_SEED_Q
    errors = []
    while len(errors) < points:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if truth.surface.edge_distance_m(x, y) < margin_m:
            continue
        foot, normal = truth.surface_point(x, y)
        q = press_pad(robot, model, data, foot, normal, depth_m, q)
        pad = model.geom(mjcf.PAD_GEOM).id
        dists = [data.contact[i].dist for i in range(data.ncon)
                 if pad in (data.contact[i].geom1, data.contact[i].geom2)]
        errors.append(min(dists) + depth_m if dists else np.inf)
    return np.asarray(errors)
