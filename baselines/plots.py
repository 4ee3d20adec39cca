"""Figures of an evaluation for a person: force, path error, 3D path, removal."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from baselines.evaluation import EvaluationResult
from baselines.files import write_with
from baselines.metrics import removal_profile
from planners.cartesian_path import ArcLengthPath
from planners.parts import Workpiece
from surface_finish_env.removal import RemovalMap, removal_metrics


def save_plots(result: EvaluationResult, path: ArcLengthPath, out_dir: str | Path,
               title: str = "") -> list[Path]:
    """Write force_vs_time.png, path_error.png, path_3d.png and removal.png for the first
    episode into ``out_dir``; returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = result.logs[0]
    t = np.asarray(log.time_s)
    contact = np.asarray(log.in_contact, dtype=bool)
    files = []

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, log.normal_force_N, lw=0.6, color="0.6", label="contact force (raw)")
    ax.plot(t, log.filtered_normal_force_N, lw=1.2, label="sensor, 70 Hz low-pass")
    ax.axhline(log.force_target_N, color="k", ls="--", lw=1, label="target")
    ax.set(xlabel="time [s]", ylabel="normal force [N]", title=f"{title} normal force")
    ax.legend(loc="lower right")
    files.append(_save(fig, out / "force_vs_time.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    arc = np.asarray(log.arc_length_m)
    err = np.asarray(log.path_error_m) * 1e3
    ax.plot(arc[contact], err[contact], ".", ms=2, label="in contact")
    ax.plot(arc[~contact], err[~contact], ".", ms=2, color="0.7", label="off the part")
    ax.set(xlabel="arc length [m]", ylabel="path error [mm]", title=f"{title} path error")
    ax.legend()
    files.append(_save(fig, out / "path_error.png"))

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    desired = path.position(np.linspace(0.0, path.duration_s, 400))
    tip = result.tip_paths_world[0]
    ax.plot(*desired.T, "k--", lw=1, label="desired")
    ax.plot(*tip.T, lw=1, label="pad tip")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=f"{title} path")
    ax.legend()
    files.append(_save(fig, out / "path_3d.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    centres, removal = removal_profile(arc, log.normal_force_N, contact, log.dt,
                                       log.path_length_m)
    mean = removal[removal > 0].mean() if np.any(removal > 0) else 1.0
    ax.step(centres, removal / mean, where="mid")
    ax.axhline(1.0, color="k", ls="--", lw=1)
    ax.set(xlabel="arc length [m]", ylabel="removal / mean (Preston)",
           title=f"{title} material removal along the path")
    files.append(_save(fig, out / "removal.png"))
    return files


def _save(fig, file: Path) -> Path:
    fig.tight_layout()
    write_with(file, lambda tmp: fig.savefig(tmp, dpi=120))
    import matplotlib.pyplot as plt

    plt.close(fig)
    return file


def removal_figure(removal: RemovalMap, workpiece: Workpiece, file: str,
                   path_part_m: np.ndarray | None = None, title: str = "") -> str:
    """The depth map over the part (µm, or nm below 1 µm) with the region's edge and the pad's
    path, and the histogram of depth / mean over the region; written as PNG to ``file``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = removal_metrics(removal)
    mean = metrics["removal_depth_mean_m"]
    scale, unit = (1e9, "nm") if not (np.isfinite(mean) and mean >= 1e-6) else (1e6, "µm")
    depth_um = np.ma.masked_where(~workpiece.surface.inside(
        *np.meshgrid(removal.x_m, removal.y_m)), removal.depth_m * scale)
    x_mm, y_mm = removal.x_m * 1e3, removal.y_m * 1e3
    span = (x_mm[-1] - x_mm[0], y_mm[-1] - y_mm[0])
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(10, 6.2),
                                   gridspec_kw={"width_ratios": [max(span[0] / span[1], 0.35) * 3,
                                                                 1.6]})
    vmax = 2.0 * mean * scale if np.isfinite(mean) and mean > 0 else None
    mesh = ax.pcolormesh(x_mm, y_mm, depth_um, shading="nearest", cmap="viridis", vmin=0.0,
                         vmax=vmax, rasterized=True)
    fig.colorbar(mesh, ax=ax, label=f"removed depth [{unit}]", shrink=0.85)
    ax.contour(x_mm, y_mm, removal.region_mask.astype(float), levels=[0.5], colors="w",
               linewidths=1.0, linestyles="--")
    if path_part_m is not None:
        ax.plot(path_part_m[:, 0] * 1e3, path_part_m[:, 1] * 1e3, color="r", lw=0.3, alpha=0.7)
    ax.set(xlabel="x (part) [mm]", ylabel="y (part) [mm]", aspect="equal",
           title=title or f"{workpiece.name}: removal map")
    region = removal.depth_m[removal.region_mask]
    if region.size and mean > 0:
        hist.hist(region / mean, bins=60, range=(0.0, 2.0), color="C0")
    hist.axvline(0.5, color="k", ls=":", lw=1)
    hist.set(xlabel="depth / mean (finished region)", ylabel="cells",
             title=f"CoV {metrics['removal_depth_cov']:.3f}, covered "
                   f"{metrics['coverage_fraction']:.3f}")
    fig.tight_layout()
    write_with(file, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return file
