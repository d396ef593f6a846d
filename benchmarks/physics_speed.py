"""The closed loop at two plant steps, side by side: the fast default against the 1 ms reference.

For each step: wall time of the simulation and of the judging, the real-time factor, and the outcomes
that must agree (success, executed robustness, minimum obstacle and self distances, grasp stretch,
contacts, object error).

    .venv/bin/python benchmarks/physics_speed.py [--scenario data/paper.yaml] [--steps 0.001 0.002] [--until T]
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import time

import pandas as pd

from mmtrack import analysis
from mmtrack.closed_loop import simulate_closed_loop
from mmtrack.plan import plan_offline
from mmtrack.scenario import load_scenario
from mmtrack.team import initial_configuration


def with_step(scenario, dt: float):
    plant = copy.deepcopy(scenario.simulation.plant)
    plant.time_step = dt
    return dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, plant=plant))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="data/paper.yaml")
    parser.add_argument("--steps", type=float, nargs="+", default=[0.001, 0.002])
    parser.add_argument("--until", type=float, default=None)
    args = parser.parse_args(argv)
    base = load_scenario(args.scenario)
    samples = plan_offline(base).samples()
    q0 = initial_configuration(base)
    rows = []
    for dt in args.steps:
        s = with_step(base, dt)
        result = simulate_closed_loop(s, samples, until=args.until, q0=q0)
        t0 = time.perf_counter()
        e = analysis.judge(s, samples, result).execution
        judge_s = time.perf_counter() - t0
        rows.append(dict(time_step_ms=1000 * dt, success=analysis.is_success(e)[0], sim_wall_s=e.wall_time_s,
                         judge_s=judge_s, rtf=e.real_time_factor, robustness=e.stl_robustness_executed,
                         min_obstacle_m=e.min_obstacle_distance_m, min_self_m=e.min_self_distance_m,
                         grasp_stretch_mm=1000 * e.grasp_stretch_max_m, contacts=e.contacts["count"],
                         object_error_max_m=e.object_position_error_max_m))
        print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    pd.set_option("display.width", 200)
    print(table.to_string(index=False, float_format="{:.4g}".format))
    if len(rows) >= 2:
        ref, fast = rows[0], rows[-1]
        print(f"RTF ratio {fast['rtf'] / ref['rtf']:.2f}; "
              f"robustness diff {abs(fast['robustness'] - ref['robustness']):.4f}; "
              f"min obstacle diff {1000 * abs(fast['min_obstacle_m'] - ref['min_obstacle_m']):.1f} mm; min self diff "
              f"{1000 * abs(fast['min_self_m'] - ref['min_self_m']):.1f} mm; stretch diff "
              f"{abs(fast['grasp_stretch_mm'] - ref['grasp_stretch_mm']):.2f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
