"""A sheet with a rectangular cut-out, as an open surface mesh, finished with finish's defaults.

    python benchmarks/bench_cutout_part.py --out DIR [--mesh-only | --measure-only | --replay]
        [--workers K]

Writes ``DIR/cutout_sheet.stl`` (a gently curved 0.30 × 0.24 m sheet, 4 mm triangles, a
60 × 40 mm cut-out off centre: its faces removed, so the mesh is open with a hole), runs
``surface-finish finish --workpiece DIR/cutout_sheet.stl --out DIR/run`` with every other
setting at its default (``--workers``: the pieces planned side by side, default finish's),
and prints what the issue asks of it: completion, coverage of the region around the hole,
in-contact samples inside the hole (the cut-out grown by the pad's radius), force RMSE on
the passes and removal-depth CoV. ``--measure-only`` reads those figures again from an earlier
run's ``DIR/run``. ``--replay`` runs the env again on that run's
plan (``DIR/run/plan.npz``, no planning: ``baselines.finishing.run_plan``) with the code as it is
now, writes the run's files of ``finish`` into ``DIR/replay`` (its ``summary.json`` keeps the
plan's keys of ``DIR/run/summary.json``) and prints the figures of the replay.

What is measured (docs/regions.md, "The cut-out sheet"):

- **Inside the hole**: in-contact samples whose pad tip lies within the pad's radius of the
  cut-out (the cut-out grown by a disc of that radius, its corners rounded: there the pad
  overlaps it).
- **Coverage around the hole**: the share of the region the margin leaves (the removal map's
  ``margin_mask``: the footprint at least the margin from the outline and from the hole)
  within 40 mm of the hole with any removal. The map's finished region (``region_mask``, inset
  by the margin plus the contact spot's radius) within the same 40 mm is printed too.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

# centre x, y and half sizes [m] in the sheet's frame, its sides on the triangles' edges
# (CELL from -SIZE / 2): the faces the mesh leaves out are exactly the cut-out
HOLE = (0.04, 0.008, 0.03, 0.02)
SIZE = (0.30, 0.24)  # [m]
CELL = 0.004  # [m]
PAD_RADIUS_M = 0.015  # the pad's (planners.robot.ToolSpec)


def sheet_height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 0.05 - (x**2 + y**2) / 2.0  # [m]: a 1 m radius bowl, lowest at the edge


def in_hole(x: np.ndarray, y: np.ndarray, grow_m: float = 0.0) -> np.ndarray:
    """Whether (x, y) lies in the cut-out grown by ``grow_m`` on every side (square corners:
    the faces the mesh leaves out)."""
    cx, cy, hx, hy = HOLE
    return (np.abs(x - cx) <= hx + grow_m) & (np.abs(y - cy) <= hy + grow_m)


def hole_distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Plan distance [m] from (x, y) to the cut-out (0 inside it)."""
    cx, cy, hx, hy = HOLE
    return np.hypot(np.maximum(np.abs(x - cx) - hx, 0.0), np.maximum(np.abs(y - cy) - hy, 0.0))


def write_mesh(path: Path) -> Path:
    """The sheet as an open triangle mesh with the cut-out's faces removed (STL)."""
    import trimesh

    xs = np.arange(-SIZE[0] / 2, SIZE[0] / 2 + 1e-9, CELL)
    ys = np.arange(-SIZE[1] / 2, SIZE[1] / 2 + 1e-9, CELL)
    X, Y = np.meshgrid(xs, ys)
    vertices = np.column_stack([X.ravel(), Y.ravel(), sheet_height(X, Y).ravel()])
    nx = xs.size
    faces = []
    for j in range(ys.size - 1):
        for i in range(nx - 1):
            cx, cy = (xs[i] + xs[i + 1]) / 2, (ys[j] + ys[j + 1]) / 2
            if in_hole(np.array(cx), np.array(cy)):
                continue
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1
            faces += [(a, b, d), (a, d, c)]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=False)
    mesh.export(path)
    return path


def measure(out: Path, run: str = "run") -> dict:
    """The issue's figures of the run in ``out / run`` (module docstring)."""
    from planners.parts import load_workpiece

    summary = json.loads((out / run / "summary.json").read_text())
    workpiece = load_workpiece(out / "cutout_sheet.stl")
    with np.load(out / run / "rollout.npz") as r:
        tips = workpiece.to_local(r["pad_tip_world_m"])
        contact = r["in_contact"].astype(bool)
    near = hole_distance(tips[:, 0], tips[:, 1])
    with np.load(out / run / "removal_map.npz") as m:
        X, Y = np.meshgrid(m["x_m"], m["y_m"])
        around = (hole_distance(X, Y) <= 0.04) & ~in_hole(X, Y)
        removed = m["depth_m"] > 0.0
        margin_band = m["margin_mask"] & around
        region_band = m["region_mask"] & around
    return {**summary,
            "in_contact_inside_hole": int(np.sum(contact & (near < PAD_RADIUS_M))),
            "in_contact_inside_hole_square": int(np.sum(
                contact & in_hole(tips[:, 0], tips[:, 1], PAD_RADIUS_M))),
            "closest_contact_to_hole_m": float(near[contact].min()),
            "coverage_around_hole": float(removed[margin_band].mean()),
            "coverage_around_hole_finished_region": float(removed[region_band].mean())}


def replay(out: Path) -> Path:
    """The env again on ``out/run``'s plan with finish's defaults (module docstring): the
    program rebuilt (IK only, checked against the run's ``waypoints.npy``), the plan's task
    loaded from its ``plan.npz``; returns ``out/replay``."""
    from baselines.finishing import FinishSettings, run_plan, write_run_outputs
    from planners.programs import raster_waypoints
    from planners.robot import load_robot
    from surface_finish_env.config import SetupConfig
    from surface_finish_env.env import resolve_workpiece
    from surface_finish_env.planned_task import PlannedTaskData

    run, folder = out / "run", out / "replay"
    summary = json.loads((run / "summary.json").read_text())
    robot = load_robot(summary["robot"])
    workpiece = resolve_workpiece(SetupConfig(robot=robot.name,
                                              workpiece=str(out / "cutout_sheet.stl")))
    settings = FinishSettings()
    program = raster_waypoints(robot, workpiece, settings.raster)
    if not np.array_equal(program.q, np.load(run / "waypoints.npy")):
        raise SystemExit(f"the program differs from {run / 'waypoints.npy'}: plan it again")
    task_data = PlannedTaskData.load(run / "plan.npz")
    result = run_plan(robot, workpiece, task_data, program.q, program.raster.stage_on_pass(),
                      settings)
    model = result.removal_model
    summary.update({"path_length_m": result.path_length_m, "run_wall_s": result.run_wall_s,
                    **result.metrics, **result.removal_figures,
                    "preston_coefficient": model.preston_coefficient_m2_per_N,
                    "pressure_distribution": model.pressure})
    folder.mkdir(exist_ok=True)
    write_run_outputs(folder, workpiece, result.rollout, result.removal, summary,
                      title=f"{workpiece.name}: replay of the plan, {summary['n_passes']} "
                            f"passes, v_d {task_data.speed_mps:.3f} m/s")
    return folder


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--mesh-only", action="store_true")
    p.add_argument("--measure-only", action="store_true")
    p.add_argument("--replay", action="store_true")
    from baselines.finishing import FinishSettings

    workers = FinishSettings().workers
    p.add_argument("--workers", type=int, default=workers,
                   help=f"pieces planned side by side (finish's --workers; default {workers})")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    code, run = "not run (--measure-only)", "run"
    if args.replay:
        code, run = f"not run (--replay: {replay(args.out)})", "replay"
    elif not args.measure_only:
        mesh = write_mesh(args.out / "cutout_sheet.stl")
        print(f"wrote {mesh}")
        if args.mesh_only:
            return
        from baselines.cli import main as cli

        code = cli(["finish", "--workpiece", str(mesh), "--out", str(args.out / "run"),
                    "--workers", str(args.workers), "--overwrite", "--json",
                    str(args.out / "summary.json")])
        if not (args.out / "summary.json").exists():
            raise SystemExit(code)  # failed before the run: nothing to measure
    f = measure(args.out, run)
    print(f"finish exit {code}: completion {f['completion_rate']:.2f} "
          f"({f['termination_reason']} at {100.0 * f['finished_fraction']:.1f} % of the path), "
          f"coverage "
          f"{f['coverage_fraction']:.3f} (finished region), {f['coverage_around_hole']:.3f} "
          f"(region left by the margin, within 40 mm of the hole; finished region there: "
          f"{f['coverage_around_hole_finished_region']:.3f}), in-contact samples within the "
          f"pad radius of the hole {f['in_contact_inside_hole']} (in the square-grown cut-out: "
          f"{f['in_contact_inside_hole_square']}; closest contact "
          f"{f['closest_contact_to_hole_m'] * 1e3:.1f} mm), force RMSE "
          f"{f['force_rmse_N']:.3f} N, depth CoV {f['removal_depth_cov']:.3f}, "
          f"{f['n_waypoints']} waypoints, {f['n_passes']} passes, plan "
          f"{f['plan_wall_s']:.0f} s, v_d {f['speed_mps']:.4f} m/s")


if __name__ == "__main__":
    main()
