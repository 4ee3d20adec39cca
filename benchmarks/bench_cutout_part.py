"""A sheet with a rectangular cut-out, as an open surface mesh, finished with finish's defaults.

    python benchmarks/bench_cutout_part.py --out DIR [--mesh-only]

Writes ``DIR/cutout_sheet.stl`` (a gently curved 0.30 × 0.24 m sheet, 4 mm triangles, a
60 × 40 mm cut-out off centre: its faces removed, so the mesh is open with a hole), runs
``surface-finish finish --workpiece DIR/cutout_sheet.stl --out DIR/run`` with every other
setting at its default, and prints what the issue asks of it: completion, coverage of the
region around the hole, in-contact samples inside the hole (the cut-out grown by the pad's
radius), force RMSE on the passes and removal-depth CoV.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

HOLE = (0.04, 0.01, 0.03, 0.02)  # centre x, y and half sizes [m] in the sheet's frame
SIZE = (0.30, 0.24)  # [m]
CELL = 0.004  # [m]
PAD_RADIUS_M = 0.015  # the pad's (planners.robot.ToolSpec)


def sheet_height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 0.05 - (x**2 + y**2) / 2.0  # [m]: a 1 m radius bowl, lowest at the edge


def in_hole(x: np.ndarray, y: np.ndarray, grow_m: float = 0.0) -> np.ndarray:
    cx, cy, hx, hy = HOLE
    return (np.abs(x - cx) <= hx + grow_m) & (np.abs(y - cy) <= hy + grow_m)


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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--mesh-only", action="store_true")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    mesh = write_mesh(args.out / "cutout_sheet.stl")
    print(f"wrote {mesh}")
    if args.mesh_only:
        return
    from baselines.cli import main as cli

    run = args.out / "run"
    code = cli(["finish", "--workpiece", str(mesh), "--out", str(run), "--overwrite",
                "--json", str(args.out / "summary.json")])
    summary = json.loads((args.out / "summary.json").read_text())
    from planners.parts import load_workpiece

    workpiece = load_workpiece(mesh)
    with np.load(run / "rollout.npz") as r:
        tips = workpiece.to_local(r["pad_tip_world_m"])
        contact = r["in_contact"].astype(bool)
    inside = int(np.sum(contact & in_hole(tips[:, 0], tips[:, 1], PAD_RADIUS_M)))
    with np.load(run / "removal_map.npz") as m:
        X, Y = np.meshgrid(m["x_m"], m["y_m"])
        region = m["region_mask"]
        band = region & in_hole(X, Y, 0.04) & ~in_hole(X, Y, 0.0)
        removed = m["depth_m"] > 0.0
        around = float(removed[band].mean()) if band.any() else float("nan")
    print(f"finish exit {code}: completion {summary['completion_rate']:.2f}, coverage "
          f"{summary['coverage_fraction']:.3f} (region), {around:.3f} (40 mm around the hole), "
          f"in-contact samples inside the hole (grown by the pad radius) {inside}, force RMSE "
          f"{summary['force_rmse_N']:.3f} N, depth CoV {summary['removal_depth_cov']:.3f}, "
          f"{summary['n_waypoints']} waypoints, {summary['n_passes']} passes, plan "
          f"{summary['plan_wall_s']:.0f} s, v_d {summary['speed_mps']:.4f} m/s")


if __name__ == "__main__":
    main()
