"""Figures of an evaluation for a person: force, path error, 3D path, removal."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from baselines.evaluation import EvaluationResult
from baselines.files import write_with
from baselines.metrics import removal_profile
from planners.cartesian_path import ArcLengthPath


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
