"""The reference with its force loop scheduled by contact phase, against one set of gains.

    python benchmarks/bench_force_schedule.py ROBOT EPISODES SCENARIO [SCENARIO ...]

Per scenario, the reference policy with: the paper's loop (``ControllerGains.paper()``), its
gains scaled x3 and x4 in every phase, and the schedule (landing gains, then the tracking
scales once the contact has settled: ``tracking_k_fp_scale``, ``tracking_k_fd_scale``) at x4
on both and as tuned for the robot (``ControllerGains.tuned``), on seeds 1000.. (never used
for tuning): force RMSE, worst touch-down speed, force max, completion.
"""
import sys
import time
from dataclasses import replace

from baselines.evaluation import evaluate_episodes
from baselines.policies import reference_policy
from planners.controller import ControllerGains
from surface_finish_env.scenarios import make_scenario_env

robot = sys.argv[1]
n = int(sys.argv[2])
seed0 = 1000
g0 = ControllerGains.paper()
configs = {"paper x1": g0,
           "fixed x3": replace(g0, k_fp=g0.k_fp * 3, k_fd=g0.k_fd * 3),
           "fixed x4": replace(g0, k_fp=g0.k_fp * 4, k_fd=g0.k_fd * 4),
           "sched x4": replace(g0, tracking_k_fp_scale=4.0, tracking_k_fd_scale=4.0),
           "tuned": ControllerGains.tuned(robot)}
for scen in sys.argv[3:]:
    env = make_scenario_env(scen, robot=robot)
    for name, g in configs.items():
        t = time.perf_counter()
        m = evaluate_episodes(env, reference_policy(env, g), n, seed0).metrics
        print(f"{scen:12s} {name:9s} force {m['force_rmse_N']:.3f} N, impact "
              f"{m['impact_normal_velocity_mps'] * 1e3:5.1f} mm/s, max {m['force_max_N']:.1f} N, "
              f"completion {m['completion_rate']:.2f} ({time.perf_counter() - t:.0f} s)",
              flush=True)
