"""Parts: load time, surface error against the truth, MuJoCo contact error and step time.

    python benchmarks/bench_parts.py [--contacts 20] [--steps 1000] [--out results.json]

Cases: every built-in part (its own closed form is its surface, so no surface error), and a
solid mesh (binary STL, 3 mm edges) and a noisy scan (σ 0.2 mm, 1 point/mm², 3 % stray
returns, a 28 mm hole) generated from the blade's closed form, whose truth is the blade.

- load: ``load_workpiece`` wall time (after one warm-up load, so imports are not counted);
- surface error: max / RMS height and max normal angle of the loaded surface against the
  truth at 20000 random points 10 mm inside the footprint's edge;
- contact: the pad pressed 0.3 mm into the *true* surface at ``--contacts`` random points,
  the tool on the true normal (IK), ``mj_forward``: the depth error (MuJoCo's penetration
  against the 0.3 mm) and the position error (distance from MuJoCo's contact point on the
  workpiece side to the true contact point, the foot of the pad centre on the truth);
- step: env steps/s (``task="waypoint-curve"`` at 0.1 m/s, a zero action, ``--steps`` steps) and raw
  ``mj_step``/s on the same model, per collision kind. Every part here collides as a
  heightfield (its finishing side is a height function); the ``kind`` column says so.

Prints a markdown table; writes nothing unless ``--out`` is given (JSON).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from planners.inverse_kinematics import solve_tcp_ik
from planners.parts import BUILTIN_PARTS, BladeGeometry, HeightSurface, Workpiece, load_workpiece
from planners.parts.mesh_export import grid_mesh
from planners.programs import DEFAULT_SEED_Q, FinishingPath
from planners.robot import load_robot
from surface_finish_env import mjcf

TRAVEL_WORLD = np.array([[0.0, -1.0, 0.0]])  # the tool's y axis, made normal to z

PLACEMENT = (0.85, 0.0, 0.05)
MARGIN_M = 0.01
DEPTH_M = 3e-4


def blade_mesh(path: Path, nodes: tuple[int, int] = (81, 201), base_z_m: float = -0.08) -> None:
    """A closed solid: the blade's surface over its rectangle, vertical walls, flat bottom."""
    grid_mesh(BladeGeometry(), nodes, solid=True, base_z_m=base_z_m).export(path)


def blade_scan(path: Path, seed: int = 0) -> None:
    """Points on the blade, 1 per mm², σ 0.2 mm noise, 3 % strays 2-30 mm off, a 28 mm hole."""
    truth = BladeGeometry()
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = truth.bounds_m
    count = int((x1 - x0) * (y1 - y0) * 1e6)
    x, y = rng.uniform(x0, x1, count), rng.uniform(y0, y1, count)
    keep = np.hypot(x - 0.03, y - 0.1) > 0.014
    x, y = x[keep], y[keep]
    points = np.column_stack([x, y, truth.height(x, y) + rng.normal(0.0, 2e-4, x.size)])
    strays = int(0.03 * len(points))
    sx, sy = rng.uniform(x0, x1, strays), rng.uniform(y0, y1, strays)
    off = rng.choice([-1.0, 1.0], strays) * rng.uniform(0.002, 0.03, strays)
    points = np.vstack([points, np.column_stack([sx, sy, truth.height(sx, sy) + off])])
    np.savetxt(path, points[rng.permutation(len(points))])


def surface_error(loaded: HeightSurface, truth: HeightSurface) -> dict[str, float]:
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = truth.bounds_m
    x, y = rng.uniform(x0, x1, 20000), rng.uniform(y0, y1, 20000)
    keep = truth.edge_distance_m(x, y) >= MARGIN_M
    x, y = x[keep], y[keep]
    error = loaded.height(x, y) - truth.height(x, y)
    cosine = np.clip(np.sum(loaded.normal(x, y) * truth.normal(x, y), axis=-1), -1.0, 1.0)
    return {"max_height_m": float(np.abs(error).max()),
            "rms_height_m": float(np.sqrt(np.mean(error**2))),
            "max_normal_deg": float(np.degrees(np.arccos(cosine)).max())}


def contact_errors(model: mujoco.MjModel, robot, truth: Workpiece, count: int) -> dict:
    """Depth and position errors of MuJoCo's pad contact against the truth (module docstring)."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    pad, part = model.geom(mjcf.PAD_GEOM).id, model.geom(mjcf.WORKPIECE_GEOM).id
    x0, x1, y0, y1 = truth.surface.bounds_m
    q = DEFAULT_SEED_Q
    depth, position = [], []
    while len(depth) < count:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if truth.surface.edge_distance_m(x, y) < MARGIN_M + 0.01:
            continue
        foot, normal = truth.surface_point(x, y)
        R = FinishingPath.along(foot[None], normal[None], TRAVEL_WORLD).R_world_tool[0]
        q = solve_tcp_ik(robot, pin.SE3(R, foot - DEPTH_M * normal), q).q
        data.qpos[:] = 0.0
        data.qpos[:6] = q
        mujoco.mj_forward(model, data)
        contacts = [data.contact[i] for i in range(data.ncon)
                    if {data.contact[i].geom1, data.contact[i].geom2} == {pad, part}]
        if not contacts:
            depth.append(math.inf)
            position.append(math.inf)
            continue
        c = min(contacts, key=lambda k: k.dist)
        n = np.asarray(c.frame[:3])  # from geom1 to geom2
        on_part = c.pos - 0.5 * c.dist * n if c.geom1 == part else c.pos + 0.5 * c.dist * n
        depth.append(abs(-c.dist - DEPTH_M))
        position.append(float(np.linalg.norm(on_part - foot)))
    return {"depth_max_m": float(np.max(depth)), "position_max_m": float(np.max(position)),
            "position_rms_m": float(np.sqrt(np.mean(np.square(position))))}


def step_rates(source, steps: int) -> dict[str, float]:
    import gymnasium as gym

    import surface_finish_env  # noqa: F401

    env = gym.make("SurfaceFinish-v1", workpiece=source, placement=PLACEMENT,
                   task="waypoint-curve").unwrapped
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    done, elapsed = 0, 0.0
    while done < steps:  # only the steps are timed, not the resets after an episode ends
        t0 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - t0
        done += 1
        if terminated or truncated:
            env.reset(seed=0)
    env_rate = done / elapsed
    data = mujoco.MjData(env.model)
    data.qpos[:] = env.data.qpos
    n = steps * env.frame_skip
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(env.model, data)
    return {"env_steps_per_s": env_rate, "mj_steps_per_s": n / (time.perf_counter() - t0),
            "hfield": f"{int(env.model.hfield_nrow[0])}x{int(env.model.hfield_ncol[0])}"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--contacts", type=int, default=20)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    args = parser.parse_args()
    robot = load_robot("ur10")
    blade = Workpiece.placed(BladeGeometry(), PLACEMENT, "blade")
    with tempfile.TemporaryDirectory() as tmp:
        mesh, scan = Path(tmp) / "blade_solid.stl", Path(tmp) / "blade_scan.xyz"
        blade_mesh(mesh)
        blade_scan(scan)
        cases = [(name, name, None) for name in sorted(BUILTIN_PARTS)]
        cases += [("blade mesh (STL solid)", str(mesh), blade),
                  ("blade scan (.xyz)", str(scan), blade)]
        results = {}
        for label, source, truth in cases:
            load_workpiece(source, PLACEMENT)  # warm-up: imports, caches
            t0 = time.perf_counter()
            wp = load_workpiece(source, PLACEMENT)
            load_s = time.perf_counter() - t0
            row = {"load_s": load_s, "kind": "heightfield"}
            if truth is not None:
                row.update(surface_error(wp.surface, truth.surface))
            reference = truth if truth is not None else wp
            row.update(contact_errors(mjcf.build_model(robot, wp), robot, reference,
                                      args.contacts))
            row.update(step_rates(source, args.steps))
            results[label] = row
    header = ("| part | load | max height err | RMS height err | max normal err | contact depth "
              "err (max) | contact position err (max / RMS) | collision | env steps/s | "
              "mj_step/s |")
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for label, r in results.items():
        surf = (f"{r['max_height_m'] * 1e3:.4f} mm | {r['rms_height_m'] * 1e3:.4f} mm | "
                f"{r['max_normal_deg']:.3f}°" if "max_height_m" in r else "(closed form) | | ")
        print(f"| {label} | {r['load_s'] * 1e3:.1f} ms | {surf} | "
              f"{r['depth_max_m'] * 1e3:.4f} mm | {r['position_max_m'] * 1e3:.4f} / "
              f"{r['position_rms_m'] * 1e3:.4f} mm | {r['kind']} {r['hfield']} | "
              f"{r['env_steps_per_s']:.0f} | {r['mj_steps_per_s']:.0f} |")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
