"""Pad-on-heightfield contact and the env's metrics under whatever MuJoCo is importable.

    python benchmarks/bench_mujoco_contact.py [--points 10] [--episodes 1] [--json FILE]
    PYTHONPATH=DIR python benchmarks/bench_mujoco_contact.py   # another version, installed with
        # pip install --no-deps --target DIR mujoco==X mujoco-core==X mujoco-studio==X

(a) The static check of ``tests/test_workpiece.py::test_heightfield_contacts_lie_on_the_
analytic_surface``: the pad pressed 0.3 mm into the nominal blade (``press_pad``) at
``--points`` random points (seed 0, the test's points first), then ``mj_forward``. Per contact:
the angle between its normal and the line from its point to the pad centre (0 for an exact
sphere contact: no torque on the pad), the angle to the analytic normal at the closest surface
point of the pad centre, whether the normal is a heightfield triangle's face normal, the
contact point's offset from the centre line, and the torque of the solved contact forces
about the pad centre (in units of |F| x pad radius). Also contacts per pad-blade pair (min/max,
and how many duplicate another one) and the deepest contact's depth error against the 0.3 mm
press (the test bounds it by 10 µm).

(b) ``--episodes`` reference-controller episodes of ``--scenario`` (nominal; seeds 0, 1, ...;
``track_removal``): filtered and raw force RMSE, path RMSE, removal-profile CoV along the path
(``removal_uniformity_cov``), the removal map's area CoV (``removal_depth_cov``), and env
steps/s with the policy in the loop; then ``surface_finish_env.benchmark.measure_throughput``
(the figures of ``surface-finish bench``, fixed zero action, pad resting on the part), and
the same loops, plus ``mj_collision`` alone, per CPU second of this process (a steadier
figure than wall time on a shared machine).

(c) Along one episode: the net contact force's angle to the exact normal, the torque of the
contact forces about the pad centre, contacts per step and steps with duplicate contacts.

``--no-nativeccd`` runs it all with ``mjDSBL_NATIVECCD`` (MuJoCo's libccd pipeline).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # press_pad: the test's own pressing routine

from parts_sources import press_pad  # noqa: E402

from planners.parts import default_workpiece  # noqa: E402
from planners.programs import DEFAULT_SEED_Q  # noqa: E402
from planners.robot import load_robot  # noqa: E402
from surface_finish_env import mjcf  # noqa: E402

PRESS_DEPTH_M = 3e-4
FACE_TOL_DEG = 1e-3  # a normal within this of a triangle's face normal "is" that face normal


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    a, b = _unit(a), _unit(b)
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)))


class _HeightfieldTriangles:
    """The triangles MuJoCo builds a heightfield from (``mjc_ConvexHField``: per cell, the
    diagonal from (r, c) to (r+1, c+1)), in the heightfield geom's frame."""

    def __init__(self, model: mujoco.MjModel, hfield_id: int = 0) -> None:
        self.size = model.hfield_size[hfield_id]
        self.nrow, self.ncol = int(model.hfield_nrow[hfield_id]), int(model.hfield_ncol[hfield_id])
        adr = int(model.hfield_adr[hfield_id])
        self.z = (model.hfield_data[adr:adr + self.nrow * self.ncol]
                  .reshape(self.nrow, self.ncol) * self.size[2])
        self.dx = 2.0 * self.size[0] / (self.ncol - 1)
        self.dy = 2.0 * self.size[1] / (self.nrow - 1)

    def _vertex(self, r: int, c: int) -> np.ndarray:
        return np.array([-self.size[0] + c * self.dx, -self.size[1] + r * self.dy, self.z[r, c]])

    def face_normals_near(self, p_local: np.ndarray, span: int = 2) -> list[np.ndarray]:
        c0 = int(np.floor((p_local[0] + self.size[0]) / self.dx))
        r0 = int(np.floor((p_local[1] + self.size[1]) / self.dy))
        normals = []
        for r in range(max(0, r0 - span), min(self.nrow - 1, r0 + span + 1)):
            for c in range(max(0, c0 - span), min(self.ncol - 1, c0 + span + 1)):
                a, b = self._vertex(r, c), self._vertex(r + 1, c)
                d, e = self._vertex(r, c + 1), self._vertex(r + 1, c + 1)
                for p, q, s in ((b, a, e), (a, e, d)):
                    n = _unit(np.cross(q - p, s - p))
                    normals.append(n * np.sign(n[2]))
        return normals


def _set_pipeline(model: mujoco.MjModel, nativeccd: bool) -> None:
    """``nativeccd`` False: MuJoCo's libccd pipeline (``mjDSBL_NATIVECCD``), whose heightfield
    contacts get their normals fixed by ``mjc_fixNormal``."""
    if not nativeccd:
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD)


def static_contact_check(points: int = 10, seed: int = 0, nativeccd: bool = True) -> dict:
    robot = load_robot("ur10")
    workpiece = default_workpiece("ur10")
    model = mjcf.build_model(robot, workpiece)
    _set_pipeline(model, nativeccd)
    data = mujoco.MjData(model)
    pad = model.geom(mjcf.PAD_GEOM).id
    blade = model.geom(mjcf.WORKPIECE_GEOM).id
    triangles = _HeightfieldTriangles(model, int(model.geom_dataid[blade]))
    rng = np.random.default_rng(seed)
    q = DEFAULT_SEED_Q
    counts, depth_err, centre_line, exact, face_hits, offsets, torques, dups = \
        [], [], [], [], 0, [], [], 0
    wrench = np.zeros(6)
    total = 0
    for _ in range(points):
        x, y = rng.uniform(-0.08, 0.08), rng.uniform(-0.25, 0.25)
        foot, normal = workpiece.surface_point(x, y)
        q = press_pad(robot, model, data, foot, normal, PRESS_DEPTH_M, q)
        centre = data.geom_xpos[pad].copy()
        exact_normal = workpiece.closest_point(centre).normal_world
        R, P = data.geom_xmat[blade].reshape(3, 3), data.geom_xpos[blade]
        counts.append(data.ncon)
        if data.ncon == 0:
            continue
        depth_err.append(min(data.contact[i].dist for i in range(data.ncon)) + PRESS_DEPTH_M)
        force, torque, seen = np.zeros(3), np.zeros(3), []
        for i in range(data.ncon):
            c = data.contact[i]
            n = c.frame[:3].copy()
            if c.geom[0] == pad:  # make n point from the blade to the pad
                n = -n
            total += 1
            key = (np.round(c.pos, 12).tobytes(), np.round(n, 12).tobytes())
            dups += key in seen
            seen.append(key)
            centre_line.append(_angle_deg(n, centre - c.pos))
            exact.append(_angle_deg(n, exact_normal))
            n_local = R.T @ n
            p_local = R.T @ (c.pos - P)
            face = min(_angle_deg(n_local, f) for f in triangles.face_normals_near(p_local))
            face_hits += face < FACE_TOL_DEG
            off = c.pos - centre
            offsets.append(float(np.linalg.norm(off - (off @ n) * n)))
            mujoco.mj_contactForce(model, data, i, wrench)
            f = wrench[0] * n  # condim 1: the normal force only
            force += f
            torque += np.cross(c.pos - centre, f)
        if np.linalg.norm(force) > 0:
            torques.append(float(np.linalg.norm(torque)
                                 / (np.linalg.norm(force) * robot.tool.pad_radius_m)))
    return {
        "points": points,
        "contacts_per_pair_min": int(min(counts)),
        "contacts_per_pair_max": int(max(counts)),
        "contacts_per_pair_mean": float(np.mean(counts)),
        "duplicate_contacts_fraction": dups / max(total, 1),
        "max_angle_normal_vs_centre_line_deg": float(max(centre_line)),
        "max_test_cross_product": float(np.sin(np.radians(max(centre_line)))),
        "max_angle_normal_vs_exact_normal_deg": float(max(exact)),
        "face_normal_fraction": face_hits / max(total, 1),
        "max_contact_offset_from_centre_line_mm": 1e3 * float(max(offsets)),
        "max_pad_torque_over_F_R": float(max(torques, default=0.0)),
        "max_abs_deepest_depth_error_um": 1e6 * float(np.max(np.abs(depth_err))),
    }


def episode_figures(episodes: int = 1, bench_steps: int = 1000, scenario: str = "nominal",
                    nativeccd: bool = True) -> dict:
    from baselines.evaluation import evaluate_episodes
    from baselines.policies import reference_policy
    from surface_finish_env.benchmark import measure_throughput
    from surface_finish_env.removal import region_depth_cov
    from surface_finish_env.scenarios import make_scenario_env

    env = make_scenario_env(scenario, robot="ur10", track_removal=True)
    _set_pipeline(env.model, nativeccd)
    keys = ("force_rmse_N", "force_rmse_raw_N", "path_rmse_m", "removal_uniformity_cov",
            "completion_rate")
    per, steps = [], 0
    for episode in range(episodes):
        result = evaluate_episodes(env, reference_policy(env), 1, seed=episode)
        steps += len(result.logs[0].in_contact)
        row = {k: float(result.metrics[k]) for k in keys}
        row["removal_depth_cov"] = float(region_depth_cov(env.removal_map))
        row["steps_per_s"] = float(result.metrics["steps_per_s"])
        per.append(row)
    out = {k: float(np.mean([r[k] for r in per])) for k in per[0]}
    out["episodes"] = episodes
    out["env_steps"] = steps
    out["per_episode"] = per
    bench_env = make_scenario_env("nominal", robot="ur10")
    _set_pipeline(bench_env.model, nativeccd)
    throughput = measure_throughput(bench_env, np.zeros(6), steps=bench_steps, repeats=2)
    out["bench_env_steps_per_s"] = throughput.env_steps_per_s
    out["bench_raw_mj_step_per_s"] = throughput.raw_mj_step_per_s
    out.update(cpu_throughput(bench_env, bench_steps))
    return out


def cpu_throughput(env, steps: int, repeats: int = 3) -> dict:
    """``measure_throughput``'s two loops (zero action, pad resting on the part) timed in CPU
    time of this process (``time.process_time``), best of ``repeats``: less sensitive than wall
    time to other processes on a shared machine; then ``mj_collision`` alone on the resting
    state, the raw loop with collisions off (``mjDSBL_CONTACT``) and ``generic_model_rate``."""
    action = np.zeros(6, dtype=np.float32)
    env_t, raw_t = [], []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.process_time()
        for _ in range(steps):
            env.step(action)
        env_t.append(time.process_time() - t0)
        env.reset(seed=0)
        model, data = env.model, env.data
        data.ctrl[:] = 0.0
        t0 = time.process_time()
        for _ in range(steps * env.frame_skip):
            mujoco.mj_step(model, data)
        raw_t.append(time.process_time() - t0)
    env.reset(seed=0)
    collision_t = []
    for _ in range(repeats):  # the pad-heightfield collision alone, pad resting on the part
        t0 = time.process_time()
        for _ in range(steps * env.frame_skip // 4):
            mujoco.mj_collision(env.model, env.data)
        collision_t.append(time.process_time() - t0)
    flags = env.model.opt.disableflags
    env.model.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    free_t = []
    for _ in range(repeats):  # the same raw loop with collisions off: the rest of the physics
        env.reset(seed=0)
        env.data.ctrl[:] = 0.0
        t0 = time.process_time()
        for _ in range(steps * env.frame_skip):
            mujoco.mj_step(env.model, env.data)
        free_t.append(time.process_time() - t0)
    env.model.opt.disableflags = flags
    return {"cpu_env_steps_per_s": steps / min(env_t),
            "cpu_raw_mj_step_per_s": steps * env.frame_skip / min(raw_t),
            "cpu_mj_collision_per_s": steps * env.frame_skip // 4 / min(collision_t),
            "cpu_raw_mj_step_no_contact_per_s": steps * env.frame_skip / min(free_t),
            "cpu_generic_mj_step_per_s": generic_model_rate()}


def generic_model_rate(steps: int = 5000, repeats: int = 3) -> float:
    """mj_step/s per CPU second on a model unlike the project's (12 boxes resting on a plane
    and a 20-link pendulum; no heightfield): where MuJoCo's general speed-ups show."""
    boxes = "".join(f'<body pos="{0.3 * (i % 4)} {0.3 * (i // 4)} {0.2 + 0.1 * i}"><freejoint/>'
                    '<geom type="box" size=".05 .05 .05"/></body>' for i in range(12))
    link = '<joint type="hinge" axis="0 1 0"/><geom type="capsule" fromto="0 0 0 0 0 -.1" ' \
           'size=".02"/><body pos="0 0 -.1">'
    chain = '<body pos="0 -1 2">' + link * 20 + "</body>" * 21
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><option integrator="implicitfast" cone="elliptic"/><worldbody>'
        f'<geom type="plane" size="5 5 .1"/>{boxes}{chain}</worldbody></mujoco>')
    settled = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, settled)
    best = []
    for _ in range(repeats):
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = settled.qpos, settled.qvel
        t0 = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best.append(time.process_time() - t0)
    return steps / min(best)


def episode_contact_stats(scenario: str = "nominal", nativeccd: bool = True) -> dict:
    """One reference episode (seed 0); after each env step, ``mj_forward`` on a copy of the
    state (after ``mj_step`` the contacts are those of the substep's start, the kinematics of
    its end) and, over the in-contact steps: the angle of the net contact force to the exact
    normal (the analytic surface's, at the closest point of the pad centre), the torque of the
    contact forces about the pad centre [|F| x R], and exact duplicate contacts."""
    import copy

    from baselines.policies import reference_policy
    from surface_finish_env.scenarios import make_scenario_env

    env = make_scenario_env(scenario, robot="ur10")
    _set_pipeline(env.model, nativeccd)
    policy = reference_policy(env)
    model, radius = env.model, env.robot.tool.pad_radius_m
    pad = model.geom(mjcf.PAD_GEOM).id
    obs, _ = env.reset(seed=0)
    state, start = None, np.ones(1, dtype=bool)
    angles, torques, counts, dup_steps = [], [], [], []
    while True:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, _ = env.step(action)
        data = copy.copy(env.data)
        mujoco.mj_forward(model, data)
        if data.ncon:
            centre = data.geom_xpos[pad].copy()
            force, torque, seen, dups = np.zeros(3), np.zeros(3), set(), 0
            for i in range(data.ncon):
                c = data.contact[i]
                n = -c.frame[:3] if c.geom[0] == pad else c.frame[:3].copy()
                key = (np.round(c.pos, 12).tobytes(), np.round(n, 12).tobytes())
                dups += key in seen
                seen.add(key)
                if c.efc_address >= 0:
                    f = data.efc_force[c.efc_address] * n
                    force += f
                    torque += np.cross(c.pos - centre, f)
            if np.linalg.norm(force) > 0:
                exact = env.workpiece.closest_point(centre).normal_world
                angles.append(_angle_deg(force, exact))
                torques.append(np.linalg.norm(torque) / (np.linalg.norm(force) * radius))
                counts.append(data.ncon)
                dup_steps.append(dups > 0)
        if terminated or truncated:
            break
    angles, torques = np.array(angles), np.array(torques)
    return {
        "steps_in_contact": len(angles),
        "contacts_per_step_mean": float(np.mean(counts)),
        "contacts_per_step_max": int(np.max(counts)),
        "steps_with_duplicate_contact_fraction": float(np.mean(dup_steps)),
        "net_force_vs_exact_normal_rms_deg": float(np.sqrt(np.mean(angles**2))),
        "net_force_vs_exact_normal_max_deg": float(angles.max()),
        "pad_torque_rms_F_R": float(np.sqrt(np.mean(torques**2))),
        "pad_torque_max_F_R": float(torques.max()),
    }


STATIC_ROWS = (
    ("contacts per pair (min/max)", lambda s: f"{s['contacts_per_pair_min']}/"
                                              f"{s['contacts_per_pair_max']}"),
    ("duplicate contacts [%]", lambda s: f"{100 * s['duplicate_contacts_fraction']:.0f}"),
    ("max angle normal vs centre line [deg]",
     lambda s: f"{s['max_angle_normal_vs_centre_line_deg']:.3f}"),
    ("  test's |cross| (bound 1e-6)", lambda s: f"{s['max_test_cross_product']:.3g}"),
    ("max angle normal vs exact normal [deg]",
     lambda s: f"{s['max_angle_normal_vs_exact_normal_deg']:.3f}"),
    ("normals = triangle face normals [%]", lambda s: f"{100 * s['face_normal_fraction']:.0f}"),
    ("max contact offset from centre line [mm]",
     lambda s: f"{s['max_contact_offset_from_centre_line_mm']:.3f}"),
    ("max torque on pad about centre [F*R]", lambda s: f"{s['max_pad_torque_over_F_R']:.4f}"),
    ("deepest-contact depth error [um]", lambda s: f"{s['max_abs_deepest_depth_error_um']:.2f}"),
)
EPISODE_ROWS = (
    ("force RMSE filtered [N]", "force_rmse_N", "{:.6f}"),
    ("force RMSE raw [N]", "force_rmse_raw_N", "{:.6f}"),
    ("path RMSE [mm]", "path_rmse_m", "{:.6f}"),
    ("removal profile CoV [-]", "removal_uniformity_cov", "{:.6f}"),
    ("removal depth CoV (map) [-]", "removal_depth_cov", "{:.6f}"),
    ("completion rate", "completion_rate", "{:.2f}"),
    ("env steps/s, policy in loop", "steps_per_s", "{:.0f}"),
    ("bench env steps/s (zero action)", "bench_env_steps_per_s", "{:.0f}"),
    ("bench raw mj_step/s", "bench_raw_mj_step_per_s", "{:.0f}"),
    ("env steps/s per CPU second (zero action)", "cpu_env_steps_per_s", "{:.0f}"),
    ("raw mj_step/s per CPU second", "cpu_raw_mj_step_per_s", "{:.0f}"),
    ("mj_collision/s per CPU second", "cpu_mj_collision_per_s", "{:.0f}"),
    ("raw mj_step/s per CPU s, collisions off", "cpu_raw_mj_step_no_contact_per_s", "{:.0f}"),
    ("generic model mj_step/s per CPU s", "cpu_generic_mj_step_per_s", "{:.0f}"),
)
DYNAMIC_ROWS = (
    ("contacts per step (mean/max)", lambda s: f"{s['contacts_per_step_mean']:.1f}/"
                                               f"{s['contacts_per_step_max']}"),
    ("steps with a duplicate contact [%]",
     lambda s: f"{100 * s['steps_with_duplicate_contact_fraction']:.0f}"),
    ("net force vs exact normal rms/max [deg]",
     lambda s: f"{s['net_force_vs_exact_normal_rms_deg']:.2f}/"
               f"{s['net_force_vs_exact_normal_max_deg']:.2f}"),
    ("torque on pad about centre rms/max [F*R]",
     lambda s: f"{s['pad_torque_rms_F_R']:.4f}/{s['pad_torque_max_F_R']:.4f}"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=10, help="random press points (10)")
    parser.add_argument("--episodes", type=int, default=1, help="nominal episodes (1; 0: none)")
    parser.add_argument("--bench-steps", type=int, default=1000,
                        help="env steps of the zero-action throughput run (1000)")
    parser.add_argument("--scenario", default="nominal", help="scenario of (b) (nominal)")
    parser.add_argument("--no-nativeccd", action="store_true",
                        help="run with mjDSBL_NATIVECCD (the libccd collision pipeline)")
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    args = parser.parse_args()
    nativeccd = not args.no_nativeccd
    print(f"mujoco {mujoco.__version__} ({Path(mujoco.__file__).parent})"
          + ("" if nativeccd else ", mjDSBL_NATIVECCD"))
    results = {"mujoco": mujoco.__version__, "nativeccd": nativeccd, "scenario": args.scenario}
    static = static_contact_check(args.points, nativeccd=nativeccd)
    results["static"] = static
    print(f"(a) pad pressed {PRESS_DEPTH_M * 1e3:g} mm at {args.points} random points")
    for label, fmt in STATIC_ROWS:
        print(f"  {label:44s} {fmt(static):>12s}")
    if args.episodes > 0:
        figures = episode_figures(args.episodes, args.bench_steps, args.scenario, nativeccd)
        results["episodes"] = figures
        print(f"(b) {args.scenario} reference episodes: {args.episodes} "
              f"({figures['env_steps']} steps)")
        for label, key, fmt in EPISODE_ROWS:
            value = figures[key] * (1e3 if key == "path_rmse_m" else 1.0)
            print(f"  {label:44s} {fmt.format(value):>12s}")
        dynamic = episode_contact_stats(args.scenario, nativeccd)
        results["episode_contacts"] = dynamic
        print(f"(c) contacts along one {args.scenario} episode ({dynamic['steps_in_contact']} "
              "steps in contact)")
        for label, fmt in DYNAMIC_ROWS:
            print(f"  {label:44s} {fmt(dynamic):>12s}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
