"""Footprint planner solve time: the paper's scenario, then K (time steps) and N (robots); then the
two formulations (`paper`: line_passage:centroid; `reach`: the reach band) on seeds 0-2 and N = 2, 3, 4:
feasibility, the bases' distances to their grasp points and to the object centre, and solve time.

The object trajectories are the project's own stage 2 (MAPS^2 + smoothing, `mmtrack.planning.plan.plan_object`),
planned once per seed; no re-planning here. Run: `.venv/bin/python benchmarks/footprint_scaling.py [--quick]
[--unicycle]`.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from mmtrack.config.scenario import load_scenario
from mmtrack.planning.footprint import FootprintInfeasible, plan_footprints
from mmtrack.planning.plan import plan_object

DATA = Path(__file__).resolve().parent.parent / "data"


def solver_report(r) -> str:
    """The solve's size: SNOPT time, windows, variables, obstacle rows and least superellipse margin."""
    return (f"(SNOPT {r.solve_time_s:6.2f} s, {len(r.windows)} windows, "
            f"{r.n_variables} variables, {r.n_obstacle_rows} obstacle rows, margin {r.min_superellipse_margin:+.1e})")


def distance_report(r) -> str:
    """The plan's distances base to grasp point and base to object centre, and its centroid error."""
    return (f"base-grasp <= {r.max_grasp_distance_m:.2f} m, base-object >= {r.min_object_distance_m:.2f} m, "
            f"centroid error <= {r.max_centroid_error_m:.2f} m")


def timed(scenario, p_WO, report=solver_report, time_format="7.2f", **footprint) -> str:
    """One plan with `footprint` overrides: its total time (`time_format`) and `report` of its
    FootprintReport, or the time and why it is infeasible."""
    s = dataclasses.replace(scenario, footprint=dataclasses.replace(scenario.footprint, **footprint))
    t0 = time.perf_counter()
    try:
        r = plan_footprints(s, p_WO).report
    except FootprintInfeasible as e:
        return f"{time.perf_counter() - t0:{time_format}} s  infeasible: {e}"
    return f"{r.total_time_s:{time_format}} s  {report(r)}"


def unicycles(base, p_WO) -> None:
    """Unicycle bases on quick.yaml and on the paper's world: plan time (wall and this process's CPU, which
    a loaded machine does not inflate), SNOPT's time and the plan's unicycle residual."""
    quick = load_scenario(DATA / "quick.yaml")
    for name, s, p in (("quick", quick, plan_object(quick).object_trajectory), ("paper", base, p_WO)):
        for tol in (1e-6, 1e-3):
            cpu = time.process_time()
            row = timed(s, p, unicycle_report, holonomic=False, unicycle_optimality_tolerance=tol, time_budget_s=900)
            print(f"{name} scenario, unicycle bases, optimality tolerance {tol:g}: {row}; "
                  f"CPU {time.process_time() - cpu:.1f} s")


def unicycle_report(r) -> str:
    """`solver_report` and the plan's unicycle residual and largest yaw step."""
    return (f"{solver_report(r)}, unicycle residual {r.max_unicycle_residual_m:.1e} m, "
            f"yaw step <= {r.max_yaw_step_rad:.2f} rad")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer sizes")
    ap.add_argument("--unicycle", action="store_true", help="the unicycle bases alone (quick and the paper's world)")
    args = ap.parse_args()
    base = load_scenario(DATA / "paper.yaml")
    p_WO = plan_object(base).object_trajectory
    if args.unicycle:
        return unicycles(base, p_WO)
    print(f"paper scenario, K = {base.footprint.n_steps}, N = {base.team.n_robots}: {timed(base, p_WO)}")
    for K in (125, 250) if args.quick else (125, 250, 500, 1000):
        print(f"K = {K:4d}, N = 3: {timed(base, p_WO, n_steps=K)}")
    for N in (2, 3) if args.quick else (2, 3, 4):
        team = dataclasses.replace(base.team, n_robots=N)
        print(f"K =  250, N = {N}: {timed(dataclasses.replace(base, team=team), p_WO)}")
    if not args.quick:
        unicycles(base, p_WO)
    for seed in (0,) if args.quick else (0, 1, 2):
        p_seed = p_WO if seed == base.seed else plan_object(base, seed).object_trajectory
        for N in (2, 3, 4):
            team = dataclasses.replace(base.team, n_robots=N)
            for formulation in ("paper", "reach"):
                row = timed(dataclasses.replace(base, team=team), p_seed, distance_report, "6.1f",
                            formulation=formulation)
                print(f"seed {seed}, N = {N}, {formulation:5s}: {row}")


if __name__ == "__main__":
    main()
